"""Simulator node pr_sim: integrates pr_robot_model.dynamics and publishes joint_states."""
