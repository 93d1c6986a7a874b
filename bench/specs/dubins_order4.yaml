# yaml-language-server: $schema=../../docs/spec.schema.json
# The paper's car with every moment of x, y up to order 4 (bench_c.py: compile time of a large basis).
treeringc: 1
name: dubins4
description: >
  Stochastic Dubins car: speed and heading take a random increment each step
  (w_v ~ Beta(10, 1000), w_theta ~ N(0.04, 0.03)); no inputs.
states:
  x: x + v*cos(theta)
  y: y + v*sin(theta)
  v: v + w_v
  theta: theta + w_theta
disturbances:
  w_v: {dist: beta, alpha: 10, beta: 1000}
  w_theta: {dist: normal, mean: 0.04, var: 0.03}
initial:
  x: 0
  y: 0
  v: 1
  theta: {dist: normal, mean: 0, std: 0.01}
moments: [{order: 4, of: [x, y]}]
outputs: {mean: [x, y], covariance: [x, y]}
