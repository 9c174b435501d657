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
