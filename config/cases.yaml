# The paper's three simulation cases (Section 5). The extracted text lost minus signs; these
# are the readings that best match the reported numbers (see docs/reproduction.md).
# x0 = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; target = [q1d, q2d] in m, rad.
# Angles may be written as expressions of pi.
case1:
  x0: [0.2, -0.1, 0.0, 0.0]
  target: [-0.3, 0.3]
  paper: {stage1_end_s: 9.5, stage1_q2: 0.1, stage1_dq2: 0.02, final_s: 23.0, stage2_s: 13.5}
case2:
  x0: [1.0, -pi/4, 0.0, 0.0]
  target: [0.0, pi/4]
  paper: {stage1_end_s: 11.8, final_s: 24.5, stage2_s: 12.7}
case3:
  x0: [1.0, -pi/4, 0.0, 0.0]
  target: [0.1, 7*pi/6]
  paper: {stage1_end_s: 11.5, stage1_q2: 4.1395, final_s: 22.89, stage2_s: 11.4, q2_final: 19*pi/6}
