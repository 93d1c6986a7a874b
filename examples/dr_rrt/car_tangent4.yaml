# The car of car_discs.yaml with each round obstacle also bounded through its tangent half-plane, a chance
# constraint of order 4 (plan.py --scene discs --risk best). A disc {|p - o| < r} lies inside the half-plane
# {n.(p - o) < r} for every unit vector n, so P(in the disc) <= P(r - n.(p - o) > 0); the planner takes n from
# the disc's centre o towards the car's mean at each step. That g is linear in the position, so the order-4
# basis is car_faces4.yaml's (the position's central moments up to order 4), where the order-4 disc itself
# (degree 8 in the position) does not close in minutes. `disc` (order 2) stays for its Cantelli bound: the
# planner takes the least of the two per disc, both sound, and the Cantelli baseline reads the same moments.
# The stochastic Dubins car steered by the DR-RRT example (paper, Section V).
# One step moves the car dt*v along its heading, then turns it by the commanded u_theta plus noise.
# The noise is far larger than the paper figure's N(0, 1e-8) so that the uncertainty ellipses and the
# risk bounds are visible at the scale of the 10 m scene (after 40 steps the position's standard
# deviation is about 0.1 m).
treeringc: 1
name: car_tangent4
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
# The start pose may come from an estimator as a mean and a full covariance (Scene.start_cov): position and
# heading correlated, which the moment system must not factor at t = 0.
dependent: [[x, y, theta]]
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
constraints:
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r]}
  tangent: {violated_if: "r - nx*(x - ox) - ny*(y - oy) > 0", args: [nx, ny, ox, oy, r], order: 4}
