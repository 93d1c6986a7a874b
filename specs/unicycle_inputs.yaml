# yaml-language-server: $schema=../docs/spec.schema.json
# A steered unicycle: speed and turn-rate commands are inputs, actuation noise is additive, and the
# initial heading is uncertain.
treeringc: 1
name: unicycle
description: Unicycle with speed and turn-rate inputs, Gaussian and uniform actuation noise.
constants: {dt: 0.1}
inputs: [u_v, u_theta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u_v + w_v
  theta: theta + dt*u_theta + w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.05}
  w_theta: {dist: uniform, low: -0.05, high: 0.05}
initial:
  x: 0
  y: {dist: normal, mean: 0, std: 0.1}
  v: {dist: uniform, low: 0.9, high: 1.1}
  theta: {dist: normal, mean: 0.3, std: 0.2}
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
