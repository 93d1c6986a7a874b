# The car of car_discs.yaml with its disc constraint of order 4 (plan.py --scene discs --risk best): the
# compiler adds the moments E[g^3] and E[g^4] need (the position's up to order 8: 1060 moments instead of 94).
# Raw coordinates: the central completion of this basis does not close in minutes (docs/risk-bounds.md).
# The stochastic Dubins car steered by the DR-RRT example (paper, Section V).
# One step moves the car dt*v along its heading, then turns it by the commanded u_theta plus noise.
# The noise is far larger than the paper figure's N(0, 1e-8) so that the uncertainty ellipses and the
# risk bounds are visible at the scale of the 10 m scene (after 40 steps the position's standard
# deviation is about 0.1 m).
treeringc: 1
name: car_discs4
central: false
description: >
  Dubins car with a heading input: each step x, y move dt*v along theta, the speed v takes a
  random increment w_v and the heading turns by the input u_theta plus the noise w_theta.
constants:
  dt: 0.2          # s per step
  speed: 2         # m/s nominal, so the car drives 0.4 m per step
  max_turn: 0.2    # rad per step at most; read by the planner (turning radius 0.4 / 0.2 = 2 m)
inputs: [u_theta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + w_v
  theta: theta + u_theta + w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.005}       # m/s per step (a random walk of the speed)
  w_theta: {dist: normal, mean: 0, std: 0.002}   # rad per step (steering error)
initial:
  x: 1
  y: 5
  v: speed
  theta: 0
# the start pose may come from an estimator's mean and covariance (plan.py --start-cov)
dependent: [[x, y, theta]]
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
constraints:
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r], order: 4}
