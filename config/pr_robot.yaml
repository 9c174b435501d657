# The one parameter file of the suite (ROS 2 params-file format).
# Every node loads it with `--ros-args --params-file config/pr_robot.yaml`; the offline core
# (pr-robot simulate, the planner library, the tests) reads the very same keys through
# pr_robot_model.params.load_section(). SI units throughout. Give floats as floats (2.0, not 2).
# One definition per value: what several nodes read is in /** (the force bound, the stage-2
# gains, the spin settings); keys replaced by one are still read (pr_robot_model.params.ALIASES).
/**:
  ros__parameters:
    # Table 2 of Li, Wei, Huang, Actuators 2024, 13, 278 (link 1 = slider, link 2 = passive link).
    robot:
      m1: 1.0        # kg, mass of the prismatic link (slider)
      m2: 1.0        # kg, mass of the rotational link
      l2: 0.5        # m, distance from the revolute joint to the link-2 centre of mass
      J2: 0.0833     # kg m^2, inertia of link 2 about its centre of mass
      L1: 1.0        # m, length of link 1 (drawing only)
      L2: 1.0        # m, length of link 2 (drawing only)
      # The actuator limit, a plant property (not in Table 2; issue 16): pr_sim applies at most
      # this |tau1| and counts a stronger command on sim/status. The paper's cases need <= 38 N.
      max_force_n: 200.0  # N
    # Stage-2 gains (eq. 21): pr_controller runs them and pr_planner plans every move for them
    # (PlanMove has no field for them). Schema: TrackingGains. Set them here, not per node.
    controller:
      p2: 1.0        # 1/s^2, stage-2 position gain P2
      d2: 1.8        # 1/s, stage-2 velocity gain D2
    # The actuator's force bound, the one value every reader uses (schema ForceLimit): the
    # controller saturates tau1 at it, the DE plans, re-plans and direct plans keep their peak
    # within it, a request's options.max_effort_n may not exceed it (and defaults to it).
    limits:
      max_effort_n: 2.0  # N (issue 13: the paper's stage-2 figure); 0.0 = none, as in the
                         # paper's simulations: pr-robot simulate --mode paper --max-effort 0
      # What a move may ask (schema GoalLimits; issue 16): pr_controller checks every MoveTo
      # goal against these before anything moves, pr_planner every plan_move request. Every
      # PlanOptions field > 0 (0 = configured) must lie in its range.
      q1_min: -2.0             # m, slider range: targets, plan starts, planned positions
      q1_max: 2.0              # m
      max_abs_q2: 100.0        # rad, |q2|, |q2_target| at most
      max_time_budget_s: 60.0  # s, options.time_budget_s at most
      max_b_m: 10.0            # m, options.b_max_m at most
      min_pulse_s: 0.1         # s, options.pulse_min_s / pulse_max_s (when given) at least
      max_pulse_s: 100.0       # s, options.pulse_min_s / pulse_max_s at most
      max_duration_s: 600.0    # s, options.duration_s (direct objectives) at most
      min_control_period_s: 0.0001  # s, options.control_period_s (direct) at least
      max_control_period_s: 0.1     # s, options.control_period_s (direct) at most
      max_control_ticks: 1000000    # duration / control period of a direct plan at most
      min_effort_n: 0.01       # N, options.max_effort_n (when given) at least
      min_stage2_gain: 1.0e-06  # 1/s^2, 1/s: options.p2 / options.d2 (when given) at least
      max_stage2_gain: 10000.0  # 1/s^2, 1/s: options.p2 / options.d2 at most
    # How pr_sim and pr_controller spin (pr_robot_runtime.ros_io.SpinSettings; docs/nodes.md
    # "Real-time loops"; bench/README.md); other nodes ignore them. Per node with -p or a node
    # section (pr-robot launch --rt-priority / --cpu S C / --lock-memory / --idle-poll).
    spin:
      executor: events           # events (EventsExecutor) or single (SingleThreadedExecutor)
      loop: deadline             # realtime: steps on absolute deadlines (or: timer)
      busy_wait_s: 0.0001        # s, deadline loop busy-waits this long (0.0004: p99 jitter
                                 # 0.26 ms once with the next three, at 40 % of a core)
      rt_priority: 0             # SCHED_FIFO 1-99 for every thread; 0 = normal scheduling
      cpu: -1                    # pin every thread to this CPU; -1 = no pinning
      lock_memory: false         # mlockall after start-up
      idle_poll: false           # a SCHED_IDLE spinner keeps the pinned CPU from halting
                                 # (needs cpu >= 0; here p99 jitter 0.1-0.3 ms with it)

pr_controller:
  ros__parameters:
    # Two-stage controller gains (eq. 13; P2, D2 of eq. 21 are in /**), the stage-1 exit
    # tolerances (eq. 19) and timing. Schema: ControlGains (saturation: limits.max_effort_n).
    # controller.objective (paper_k, min_time, min_effort) is per run: not set here.
    controller:
      p1: 1.0            # 1/s^2, stage-1 position gain P1
      d1: 1.8            # 1/s, stage-1 velocity gain D1
      e1: 5.0e-05        # m, stage-1 exit when |q1 - q1d| <= e1 ...
      e2: 5.0e-05        # m/s, ... and |q1_dot| <= e2
      hold_s: 10.0       # s, hold q1 at q1d after tf, then report DONE
      stage1_timeout_s: 60.0  # s (sim; offline: run time), stage 1 not ending (eq. 19) ->
                              # FAILED with the miss; 0 = never (graph only)
    # What counts as arrival (issue 13; schema GoalTolerance; docs/nodes.md "MoveTo result"):
    # a move succeeds only if it reaches DONE with every final error (at the end of the hold,
    # the result's final_error) within these; a MoveTo goal's goal_tolerance entries > 0
    # override them. pr-robot simulate / sweep judge their offline runs with these keys too.
    tolerance:
      q1_m: 0.001        # m, |q1 - q1_target|
      q2_rad: 0.001      # rad, |q2 - q2_goal|
      dq1_mps: 0.001     # m/s, |q1_dot|
      dq2_radps: 0.001   # rad/s, |q2_dot|
    # Stage-2 correction (issue 7, correction.py, docs/robustness.md). Schema: CorrectionParams.
    correction:
      mode: corrected            # corrected: re-plan stage 2 (issue 13); paper: open loop as published
      replan_period_s: 0.25      # s, receding-horizon re-plan period (trajectory clock)
      stop_fraction: 0.7         # no re-plans after tm + this * (tf - tm)
      control_period_s: 0.001    # s, force hold the re-plans assume (0: continuous law)
      dt_s: 0.001                # s, integration step of the re-plan shooting
      tol: 1.0e-06               # predicted k at which a re-plan stops
      max_iter: 6                # Gauss-Newton iterations per re-plan
      stage1_exit: 0.01          # m, m/s: e1 = e2 of eq. (19), corrected mode (0: controller's)
      identify_coupling: true    # fit c of eq. (2) online for the re-plans (law stays nominal)
      filter_gain: 0.01          # position blend per tick of the re-plan state (1: raw)
      identify_inertia: true     # also fit m1+m2, m2*l2 to the rail momentum (whole plant)
      latency_s: 0.0             # s, run-ahead: a re-plan from x(t) takes effect at t + this
      realtime_latency_s: 0.5    # s, run-ahead of a realtime controller when latency_s is 0
      direct_headroom: 0.96      # direct plans keep peak |tau1| <= this x the force bound
                                 # (force left for their re-plans; issue 13, docs/robustness.md)
      fallback: true             # sech plan fails at the switch -> direct plan for stage 2
      fallback_duration_s: 12.0  # s, duration of that fallback stage 2 (min_effort)
    # Node-only keys of pr_controller (controller_node.py, docs/nodes.md). Schema:
    # ControllerNodeParams. The per-run keys (start_on_launch, q1_target, q2_target, plan_seed,
    # plan_time_budget_s) are not set here: a node section beats a plain -p on the command line.
    node:
      mode: lockstep                # lockstep: a step per joint_states sample; realtime: timer
      rate_hz: 1000.0               # Hz, realtime: control rate (steady-clock timer)
      realtime_trigger: timer       # realtime: timer (a step per rate_hz tick) or sample (per new sample)
      joint_state_timeout_s: 1.0    # s (wall), realtime move: no joint_states -> SAFE, zero force
      lockstep_timeout_s: 5.0       # s (wall), lockstep move: none since the last answer -> SAFE
      first_sample_timeout_s: 10.0  # s (wall), accepted goal, no sample yet -> FAULT; 0 = wait
      plan_timeout_s: 30.0          # s (wall), no plan this long after stage 1 -> FAILED
      plan_retry_s: 1.0             # s (wall), no answer this long -> same request re-sent
      status_period_s: 0.05         # s (sim), controller/status period (and on stage changes)
      feedback_period_s: 0.1        # s (sim), move_to feedback period (and on stage changes)
      idle_hold: true               # lockstep, no move and nothing to hold: sim time holds
      idle_velocity_mps: 1.0e-6     # m/s, ... settled: |q1_dot| <= this and |tau1| <= ...
      idle_effort_n: 1.0e-6         # N

      # During a move these are faults: SAFE, zero force, result FAULT (issue 16)
      stall_timeout_s: 10.0         # s (wall), lockstep: only re-sends of an answered state
      max_q1_excursion_m: 1.0       # m, measured q1 this far outside limits.q1_min/q1_max
      max_speed_mps: 100.0          # m/s, measured |q1_dot| above this
      max_rate_radps: 1000.0        # rad/s, measured |q2_dot| above this
      max_abs_q2_rad: 10000.0       # rad, measured |q2| above this
      max_stamp_step_s: 5.0         # s (sim), joint_states stamp jump forward (or any back)

pr_planner:
  ros__parameters:
    # Stage-2 planner (§3): DE over (B1, B2, tm - t1, tf - tm) on k of eq. (8), then a
    # Gauss-Newton polish of the two residuals (docs/planner.md). Schema: PlannerParams.
    planner:
      mutation: 0.3          # DE differential weight F (paper: p_m = 0.3)
      crossover: 0.7         # DE crossover probability CR (paper: p_c = 0.7)
      epsilon: 0.0004        # success when k <= epsilon (paper: eps1 = 0.0004)
      b_min: -1.5            # m, bounds on the amplitudes B1, B2
      b_max: 1.5             # m
      w_min: 3.0             # s, bounds on each pulse's duration (tm - t1 and tf - tm)
      w_max: 8.0             # s
      w_max_bounded: 20.0    # s, longest pulse when a force bound is set (limits.max_effort_n
                             # > 0): 2 N needs long, gentle pulses (peak Tr'' = 324 |B| / w^2)
      goal_turns: 1          # goals q2d + 2 pi n tried: nearest to the start angle, +- this many
      popsize: 10            # population = popsize x 4
      maxiter: 300           # generations per DE run at most
      restarts: 60           # DE runs at most (fresh population each)
      stall_generations: 6   # restart a DE run whose best k has not improved this long
      stall_rtol: 0.5        # relative decrease of best k that counts as progress (0.5: halving)
      polish_below: 1.0      # polish a new DE best once its k is below this
      time_budget_s: 5.0     # s, wall-time budget of one plan (bounded plans need more search)
      seed: 0                # default RNG seed
      search_steps: 40       # RK4 steps per pulse in the global search
      final_steps: 600       # RK4 steps per pulse for the polish and the reported cost
      duration_weight: 0.0   # 1/s, search-cost bias to short stage 2: + weight (tf - 2 w_min)
      accel_weight: 0.0      # s^2/m, bias to gentle motion: + weight * peak |d2Tr/dt2|
      max_end_speed: 0.0005  # m/s, |dTr/dt(tf)| = 18 |B2| sech9 tanh9 / (tf - tm) <= this
      grid_beta: 3.0         # crowding of the RK4 grid into each pulse's middle (0 = uniform)
    # Direct planner (issue 7, direct_planner.py, docs/direct.md): one rest-to-rest B-spline
    # motion to (q1d, q2d), objectives min_time / min_effort. Schema: DirectParams.
    direct:
      spans: 16               # B-spline spans (15 free control points)
      grid_steps: 120         # RK4 steps over [0, tf] of the search model
      starts: 4               # stop after this many locally optimal shapes (or best found twice)
      restarts: 12            # DE runs at most (fresh populations, widening amplitudes)
      modes: 4                # sine modes of the DE search
      de_generations: 150     # generations per DE run at most
      de_stop: 0.01           # rad: a DE run stops once its terminal miss is below this
      de_accept: 0.05         # rad: DE results below this are polished locally
      goal_turns: 1           # goals: nearest to the start angle +- this many turns
      duration_s: 23.0        # s, default min_effort duration (paper, case 1)
      min_duration_s: 0.1     # s
      max_duration_s: 60.0    # s, longest plan
      force_margin: 0.99      # search model keeps |tau1| <= this x the bound
      tol: 1.0e-06            # rad, rad/s: terminal residual of the sampled loop after polish
      accept_cost: 0.001      # rad + rad/s: larger k of the sampled loop -> failure
      init_amplitude_m: 0.8   # m, DE bound on each sine-mode amplitude
      max_iter: 200           # iterations per local solve
      rtol: 1.0e-06           # local solve stops below this relative objective decrease
      polish_iter: 8          # Gauss-Newton iterations on the sampled loop
      time_budget_s: 10.0     # s, wall-time budget of one plan (collocation: only a cap on every
                              # phase, first call included; a plan past it fails with the reason)
      seed: 0                 # default RNG seed
      # Local solve (issue 15): collocation = CasADi/IPOPT multiple shooting over (tf, c) and
      # the loop's states from the DE swing, then the sampled-loop polish; a fixed amount of
      # work (counts, not wall time), so the same request gives the same plan at any load.
      # IPOPT failing everywhere falls back to shooting (DirectPlan.method says which).
      method: collocation     # collocation or shooting (issue 7's Gauss-Newton SQP + SLSQP)
      refine_spans: 0         # collocation: solve once more on this many spans; 0 = off
      ipopt_starts: 1         # collocation: IPOPT solves from this many accepted DE swings
      de_swings: 1            # collocation: accepted DE swings ranked before each IPOPT start
      # (1 / 1: 2 / 2 lowers the worst ratio to the optimum on the 20 pairs + cases from 1.26x to
      # 1.10x (min_time) and 2.36x to 1.40x (min_effort), but doubles the CPU: median 0.28 -> 0.62 s,
      # above the 0.5 s target; bench/README.md "Direct plans within their budget")
      ipopt_max_iter: 200     # collocation: IPOPT iterations per solve at most
      ipopt_tol: 1.0e-08      # collocation: IPOPT tol
    # Node-only keys of pr_planner (planner_node.py, docs/nodes.md). Schema: PlannerNodeParams.
    node:
      workers: 2             # plans that run at once (threads); further requests queue (FIFO)
      progress_every: 10     # log DE progress (generation, best k) every this many generations
      request_depth: 1000    # plan_move request queue depth (rmw default 10 drops bursts > 10)
      max_queue: 64          # plans per lane (running + waiting); beyond: "planner busy" at once
      answer_cache: 256      # answers kept for re-sent requests (same stamp and fields)
      warm_up_direct: auto   # direct plans' NLP builds: first (before plan_move), background, auto
      objective: paper_k     # objective of OBJECTIVE_DEFAULT requests (or min_time, min_effort)
      control_period_s: 0.001  # s, force hold of direct plans (and of the effort figures)
    # Where a plan_move request may start (planner ros_io.RequestLimits, docs/reliability.md); a
    # request outside gets success=false with the reason, before any DE run. The slider range
    # and the option ranges are the shared limits.* in /** (GoalLimits).
    limits:
      max_start_offset: 0.05   # m, |q1 - q1_target| at the start (stage 1 ended there, eq. 19)
      max_start_q1_speed: 0.05 # m/s, |q1_dot| at the start (slider at rest, eq. 19)
      max_start_q2_speed: 20.0 # rad/s, |q2_dot| at the start

pr_record:
  ros__parameters:
    # MCAP recorder (pr_robot_control/recorder_node.py, docs/recording.md). Schema: RecordParams.
    # output, topics, regex, all, exclude, case, seed, custom_data are per-run: give them with
    # -p on the command line. They are NOT set here, because a node section of a params file
    # wins over a plain `-p name:=value` (rclpy applies `/**` overrides first, then the node's).
    chunk_size: 65536          # bytes of records per zstd chunk: a SIGKILL loses at most one
    flush_period_s: 1.0        # s (wall), an open chunk is written after this at the latest
    qos_depth: 10000           # history depth of the recording subscriptions (10 s at 1 kHz)
    poll_period_s: 0.5         # s (wall) between graph polls for new topics
    drain_s: 3.0               # s (wall) at most, after SIGINT/SIGTERM, to write queued messages

pr_sim:
  ros__parameters:
    # Simulator node (pr_robot_sim/sim_node.py, docs/nodes.md). Schema: SimNodeParams. The
    # per-run keys x0 and start_paused are not set here (a node section beats a plain -p).
    sim:
      mode: lockstep             # lockstep: one step per controller answer; realtime: wall timer
      dt_s: 0.001                # s, RK4 step, force held over the step (zero-order hold)
      real_time_factor: 1.0      # realtime: simulated seconds per wall second
      publish_clock: true        # publish /clock (the nodes run with use_sim_time)
      clock_period_s: 0.01       # s (sim), /clock every 10 steps (stamps carry exact time)
      command_timeout_s: 0.1     # s (sim), realtime: last good command kept this long, then 0
      frame_id: base_link        # header.frame_id of joint_states
      resend_period_s: 0.2       # s (wall), lockstep: re-send an unanswered state this often
      status_period_s: 0.5       # s (wall), period of sim/status (also sent on each change)
      answer_timeout_s: 60.0     # s (wall), lockstep: no valid answer this long -> 0 N step
      state_bound: 1000000.0     # m, rad, m/s, rad/s: a step beyond is refused, robot stopped
