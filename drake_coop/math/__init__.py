"""Pure math of the cell: SO(3) and spatial helpers, motion signals, trajectories, the impedance
law's kernels."""
