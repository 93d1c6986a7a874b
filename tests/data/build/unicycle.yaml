treeringc: 1
name: unicycle
description: A unicycle with speed and turn-rate inputs and several disturbances.
constants:
  dt: 0.1
  k: 0.9
inputs: [speed, turn]
states:
  px: px + dt*speed*cos(heading + w_a)
  py: py + dt*speed*sin(heading + w_a)
  heading: heading + dt*turn + 2*w_a + w_b/3
  z: k*z + w_c*px + cos(0.5)*z
disturbances:
  w_a: {dist: normal, mean: 0, var: 0.01}
  w_b: {dist: uniform, low: -0.1, high: 0.2}
  w_c: {dist: normal, mean: 0.1, var: 0.02}
initial:
  px: 0
  py: {dist: normal, mean: 1, var: 0.1}
  heading: {dist: normal, mean: 0.3, std: 0.1}
  z: 1
dependent: [[px, py]]
moments: [px*py, z^2, px*z, cos(heading)*sin(heading)]
outputs: {mean: [px, py, z], covariance: [px, py]}
