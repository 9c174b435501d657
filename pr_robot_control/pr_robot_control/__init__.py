"""Two-stage controller (eq. 13, 19, 21): laws, stage machine, correction, offline loop, pr_controller."""
