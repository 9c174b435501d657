# Diagnostics of the simulator, published on `sim/status`.

# stamp = simulation time of the last step (sim clock); frame_id unused (empty).
std_msgs/Header header

# Number of integration steps taken since start (or the last ResetState).
uint64 steps

# Number of effort commands rejected since start (wrong length, non-finite, out of limits).
uint64 rejected_commands

# Why the last rejected command was rejected; empty if none was.
string last_reject_reason

# True while the simulation is paused (time does not advance).
bool paused

# True if the simulator steps only when a fresh command arrives (lockstep with the controller).
bool lockstep

# Age of the command being applied, s (sim clock) since it was received; 0 if none yet.
float64 command_age_s
