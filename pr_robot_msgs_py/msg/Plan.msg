# A plan as the planner published it on `planner/plans` (and as it is recorded): the PlanMove
# request it answers and exactly the fields of the PlanMove response.

# stamp = trajectory time 0 (the request's `stamp`); frame_id unused (empty).
std_msgs/Header header

# State the plan starts from: [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s.
float64[4] start_state

# Requested target of the prismatic joint q1, m.
float64 q1_target

# Requested target of the revolute joint q2, rad.
float64 q2_target

# True if an admissible plan was found; false otherwise (then `reason` says why).
bool success

# Human-readable reason for a failure; empty on success.
string reason

# Amplitude of the first sech pulse of the q1 reference (eq. 4), m.
float64 b1

# Amplitude of the second sech pulse of the q1 reference (eq. 4), m.
float64 b2

# Time of the first pulse's peak, s relative to header.stamp.
float64 tm

# Time at which the reference reaches the target (end of stage 2), s relative to header.stamp.
float64 tf

# Cost k of eq. 8 (dimensionless; lower is better).
float64 cost

# Number of cost evaluations the search made.
uint32 evaluations

# Number of differential-evolution generations the search ran.
uint32 generations

# Wall-clock time the planner spent, s.
float64 wall_s

# The q2 goal actually used (2*pi-equivalent of q2_target), rad.
float64 q2_goal

# The DE seed actually used.
int64 seed

# --- Added in the second session (issue 7); filled for every objective.

# The objective this plan minimised (PlanOptions.OBJECTIVE_*; DEFAULT resolved to the one used).
uint8 objective

# Trajectory family of `parameters`: 'sech2' (the paper's two sech pulses, eq. 4-5; parameters
# [q1d m, b1 m, b2 m, tm s, tf s]) or a family of the direct planner (docs/nodes.md), which
# pr_robot_planner.direct_planner.reference_from_parameters(family, parameters) rebuilds.
string family

# Flat parameters of the q1 reference in the layout `family` names (SI units; times in s
# relative to the plan's time 0). Empty on a failure.
float64[] parameters

# Duration of the planned motion (reference time 0 to the end of the move, tf), s.
float64 duration_s

# Effort of the planned closed loop: integral of tau1^2 over [0, duration_s], N^2 s
# (sampled at the control period the plan assumed). 0: not computed.
float64 effort_n2s

# Peak |tau1| of the planned closed loop, N (at the control instants). 0: not computed.
float64 peak_force_n
