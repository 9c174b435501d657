"""Two-stage controller (eq. 13, 19, 21), offline simulation, recorder and the pr-robot command."""
