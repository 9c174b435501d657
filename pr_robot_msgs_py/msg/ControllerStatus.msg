# Status of the two-stage controller, published on `controller/status`.

# stamp = time of the state sample this status describes (sim clock); frame_id unused (empty).
std_msgs/Header header

# Stage of the move (the stage machine of pr_robot_control.stages).
uint8 STAGE_IDLE=0        # no goal
uint8 STAGE_1=1           # stage 1: drive q1 to its intermediate set point, damp q2 (eq. 13)
uint8 STAGE_AWAIT_PLAN=2  # stage 1 done; waiting for the planner's PlanMove answer
uint8 STAGE_2=3           # stage 2: track the planned sech reference (eq. 19, 21)
uint8 STAGE_HOLD=4        # reference finished; holding q1 while errors settle
uint8 STAGE_DONE=5        # move finished within tolerance
uint8 STAGE_FAILED=6      # move aborted (planning failed, timeout, tolerance violated)
uint8 STAGE_SAFE=7        # safe stop: zero effort after a fault (stale state, limits)
uint8 stage

# Name of `stage` (e.g. 'STAGE_2'), for humans and logs.
string stage_name

# Time since the current stage began, s (sim clock).
float64 time_in_stage_s

# Measured state: [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s.
float64[4] state

# Tracking errors [q1 - q1_ref, q2 - q2_goal, q1_dot - q1_ref_dot, q2_dot] in m, rad, m/s, rad/s
# (q1_ref is the stage's current q1 reference).
float64[4] error

# Actuator force tau1 last commanded to the prismatic joint, N.
float64 effort

# Target position of the prismatic joint of the current goal, m.
float64 q1_target

# Target angle of the revolute joint of the current goal, rad (as requested).
float64 q2_target

# The 2*pi-equivalent q2 goal in use, rad.
float64 q2_goal

# Human-readable reason of the last stage change (why it failed / stopped); may be empty.
string reason
