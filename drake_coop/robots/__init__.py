"""The arms: parsing their models, each arm's model and compiled chain, and
the joint positions that hold a grasp."""
