"""The arms: their descriptions (model file and frames), each arm's model and compiled chain, and
the joint positions that hold a grasp."""
