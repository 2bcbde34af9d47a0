"""The arms: kinematic chains, each arm's controller model, and the cooperative (grasp)
kinematics."""
