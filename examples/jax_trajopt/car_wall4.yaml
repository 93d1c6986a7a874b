# yaml-language-server: $schema=../../docs/spec.schema.json
# The car of the trajectory-optimisation example: speed and turn-rate commands, Gaussian actuation noise,
# a slightly uncertain start. simulate() in trajopt.py samples exactly this system.
treeringc: 1
name: car_wall4
description: Unicycle with acceleration and turn-rate inputs (dt = 0.25 s), Gaussian noise on both.
constants: {dt: 0.25}
inputs: [u_a, u_w]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u_a + w_v
  theta: theta + dt*u_w + w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.01}
  w_theta: {dist: normal, mean: 0, std: 0.01}
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  v: 1
  theta: {dist: normal, mean: 0, std: 0.01}
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
# trajopt.py --risk best: the wall as a constraint of order 4, so that the basis also carries E[g^3], E[g^4] of
# g = y - wall and `risk(m, "wall", "best", wall=...)` can bound P(y > wall) below Cantelli
constraints:
  wall: {violated_if: "y - wall > 0", args: [wall], order: 4}
