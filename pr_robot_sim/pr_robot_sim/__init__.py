"""PR underactuated robot: the model (eq. 1-3, 9-10), its integrator and the simulator node."""
