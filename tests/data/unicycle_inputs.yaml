# A unicycle steered by inputs: the speed command u_v and the turn rate u_w enter every step,
# the heading starts uncertain (a von Mises angle) and the position starts uncertain too.
treeringc: 1
name: unicycle
description: >
  Unicycle with speed and turn-rate inputs, dt = 0.1; the heading takes a
  normal increment, the speed a uniform one. Used by the C/C++ backend tests.
constants:
  dt: 0.1
inputs: [u_v, u_w]
states:
  px: px + dt*(v + u_v)*cos(theta)
  py: py + dt*(v + u_v)*sin(theta)
  v: 0.9*v + w_v
  theta: theta + dt*u_w + w_theta
disturbances:
  w_v: {dist: uniform, low: -0.1, high: 0.1}
  w_theta: {dist: normal, mean: 0.0, var: 0.01}
initial:
  px: {dist: normal, mean: 1, var: 0.04}
  py: 0
  v: {dist: uniform, low: 0.5, high: 1.5}
  theta: {dist: normal, mean: 0.3, std: 0.2}
moments: [px, py, px^2, py^2, px*py]
outputs: {mean: [px, py], covariance: [px, py]}
