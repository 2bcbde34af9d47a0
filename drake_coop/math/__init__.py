"""Pure math of the cell: SO(3) and spatial helpers, motion signals, trajectories, the rigid-grasp
kinematics and the wrench split, the impedance law's kernels."""
