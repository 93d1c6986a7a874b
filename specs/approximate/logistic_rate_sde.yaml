# yaml-language-server: $schema=../../docs/spec.schema.json
treeringc: 1
name: logistic_rate_sde
description: >
  The logistic SDE dx = (r x - x^2) dt + s x dW with its growth rate r and noise s as run-time parameters,
  stepped over dt = 0.1 by RK4 on the normal closure of order 4 (`discretise: exact`): the coefficients that
  read r and s are prepared once per call, as in every parametric step. Two chance constraints read the closed
  moments: `overshoot` (x above a cap: Cantelli from E[g] and Var[g]) and `band` (x farther than sqrt(tol)
  from a target, `order: 4`: the central moments of g up to 4, so C[x^5] .. C[x^8] join the basis, each with
  its own closed row).
central: true
closure: {method: normal, order: 4}
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
parameters:
  r: 1
  s: 0.3
states:
  x: {drift: r*x - x^2, diffusion: {W: s*x}}
initial:
  x: {dist: gamma, shape: 100, scale: 0.005}
moments: [x, x^2]
outputs: {mean: [x], covariance: [x]}
constraints:
  overshoot: {violated_if: "x - cap > 0", args: [cap]}
  band: {violated_if: "(x - target)^2 - tol > 0", args: [target, tol], order: 4}
