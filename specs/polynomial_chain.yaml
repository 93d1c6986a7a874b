# yaml-language-server: $schema=../docs/spec.schema.json
# A nonlinear polynomial chain: a linear state drives a second one quadratically and a third
# multiplicatively, with non-Gaussian noise. The basis closes because each state's update is of degree 1
# in itself.
treeringc: 1
name: chain
description: Polynomial chain with quadratic and bilinear coupling; gamma, laplace and discrete noise.
constants: {a: 0.9, b: 0.8, k: 0.1}
states:
  p: a*p + w_p
  q: b*q + k*p^2 + w_q
  r: 0.7*r + k*p*q + w_r
disturbances:
  w_p: {dist: laplace, loc: 0.1, scale: 0.2}
  w_q: {dist: gamma, shape: 2, scale: 0.05}
  w_r: {dist: discrete, values: [-0.1, 0, 0.2], probs: [0.3, 0.5, 0.2]}
initial:
  p: {dist: normal, mean: 1, std: 0.3}
  q: {dist: exponential, rate: 4}
  r: 0
moments: [p, q, r, {order: 2, of: [p, q, r]}]
outputs: {mean: [p, q, r], covariance: [p, q, r]}
