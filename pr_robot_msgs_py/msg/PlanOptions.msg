# Per-request overrides of the planner's configured settings (config/pr_robot.yaml, section
# pr_planner). Each field's default (negative seed, zero otherwise) means "the configured value".

# Seed of the differential-evolution search (dimensionless). < 0: the planner's configured seed.
int64 seed -1

# Wall-clock budget of the search, s. 0: the configured budget.
float64 time_budget_s 0.0

# Objective the search minimises.
uint8 OBJECTIVE_DEFAULT=0     # the configured objective
uint8 OBJECTIVE_PAPER_K=1     # the paper's cost k of eq. 8
uint8 OBJECTIVE_MIN_TIME=2    # direct move: shortest duration under |tau1| <= max_effort_n
uint8 OBJECTIVE_MIN_EFFORT=3  # direct move: smallest effort (integral of tau1^2 dt, N^2 s) at
                              # duration_s, under |tau1| <= max_effort_n
uint8 objective 0

# Bound on the sech pulse amplitudes |B1|, |B2| (eq. 4-5), m. 0: configured bound.
float64 b_max_m 0.0

# Lower bound on the pulse timing tm (and on tf - tm), s. 0: configured bound.
float64 pulse_min_s 0.0

# Upper bound on the pulse timing tm (and on tf - tm), s. 0: configured bound.
float64 pulse_max_s 0.0

# Bound on the actuator force |tau1| along the planned reference, N. 0: configured bound.
float64 max_effort_n 0.0

# Control period used to evaluate the plan (reference sampling and q2 integration step), s.
# 0: the configured period.
float64 control_period_s 0.0

# Direct moves (OBJECTIVE_MIN_TIME / OBJECTIVE_MIN_EFFORT): duration of the move, s; for
# OBJECTIVE_MIN_EFFORT the duration at which the effort is minimised, for OBJECTIVE_MIN_TIME an
# upper bound on it. 0: the configured duration (pr_planner direct.*). Ignored by the paper's k.
float64 duration_s 0.0

# Stage-2 gains of eq. (21) of the loop that will execute the plan (the controller sends its own
# with every request, so the plan is made for the gains that track it): P2 in 1/s^2, D2 in 1/s.
# 0: the configured controller.p2 / controller.d2 (pr_robot.yaml, /**).
float64 p2 0.0
float64 d2 0.0
