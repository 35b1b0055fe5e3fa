"""Scenario loader, in-process reference run, metrics, DDS environment helper, scenarios and Fast DDS profile."""
