"""One run of the formation: the scenario loader, the in-process reference run (`inprocess`),
metrics and the run result, the launcher of the distributed run with its node parameters and
DDS environment, the shipped scenarios and the Fast DDS profile."""
