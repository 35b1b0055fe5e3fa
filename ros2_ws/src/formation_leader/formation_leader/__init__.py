"""Formation graph and virtual-leader trajectories."""
