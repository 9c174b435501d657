"""Node runtime of every pr_robot node: parameters, start-up, spinning, real time, codecs."""
