"""The core softarm_sim and softarm_control both build on (and which imports neither): config, paths,
atomic files, the Arm API, the drive wire protocol."""
