# yaml-language-server: $schema=../docs/spec.schema.json
# The paper's stochastic Dubins car started where an estimator says it is: the position and the heading
# jointly normal, correlated (a joint initial law); the speed starts at 1.
treeringc: 1
name: dubins_gaussian
description: >
  Stochastic Dubins car from a correlated normal (x, y, theta) start:
  w_v ~ Beta(10, 1000), w_theta ~ N(0.04, 0.03).
states:
  x: x + v*cos(theta)
  y: y + v*sin(theta)
  v: v + w_v
  theta: theta + w_theta
disturbances:
  w_v: {dist: beta, alpha: 10, beta: 1000}
  w_theta: {dist: normal, mean: 0.04, var: 0.03}
initial:
  v: 1
  pose:
    dist: mvnormal
    of: [x, y, theta]
    mean: [0, 0, 0.1]
    cov: [[0.04, 0.01, 0.005],
          [0.01, 0.02, -0.004],
          [0.005, -0.004, 0.01]]
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
