"""Output files (and reading them back): TUM trajectories, map_server maps, the run as a ROS 2 bag."""
