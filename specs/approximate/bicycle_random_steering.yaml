# yaml-language-server: $schema=../../docs/spec.schema.json
# The kinematic bicycle with its speed and its steering angle random states (noisy loops tracking commanded
# values): the heading increment dt*v*tan(delta)/L reads tan of a random state. With the approximate closure,
# tan(delta) is a Taylor polynomial about the running mean, tan(mean(delta)) + tan'(mean(delta)) (delta -
# mean(delta)) + ..., whose coefficients are computed from the current means before each step; cos/sin of the
# heading increment are then expanded about its running mean too (the heading itself stays exact).
treeringc: 1
name: bicycle_random_steering
description: Kinematic bicycle whose speed and steering angle are noisy states tracking commanded values.
central: true
closure: {method: normal, order: 4, taylor: 2}   # taylor 2: degree 4 takes minutes to compile
constants: {dt: 0.1, L: 2.7}
inputs: [v_ref, delta_ref]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  theta: theta + dt*v*tan(delta)/L
  v: v + 0.2*(v_ref - v) + w_v
  delta: delta + 0.3*(delta_ref - delta) + w_d
disturbances:
  w_v: {dist: normal, std: 0.3}
  w_d: {dist: normal, std: 0.02}
initial:
  x: 0
  y: 0
  theta: {dist: normal, mean: 0, std: 0.02}
  v: {dist: normal, mean: 5, std: 1}
  delta: {dist: normal, mean: 0.1, std: 0.05}
moments: [x, y, x^2, x*y, y^2]
outputs: {mean: [x, y, v], covariance: [x, y, v]}
