"""softarm_sim: MuJoCo models of the paper's arms, muscles, cameras, drive emulator, sim node."""
