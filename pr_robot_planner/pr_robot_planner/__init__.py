"""Sech trajectory (eq. 4-7), cost k (eq. 8) and differential-evolution planner with its node."""
