"""What every IASBRR node shares: the wire contract (topic names and layouts of the standard
messages, QoS, frames, lockstep stamps, the wiring table), the node runtime (the node base class,
scheduling, holdover, faults), input limits and command-line plumbing."""
