"""The PR robot plant (eq. 1-3, 9-10, rk4_step) and the parameter schema. No ROS import."""
