# yaml-language-server: $schema=../../docs/spec.schema.json
treeringc: 1
name: logistic_sde
description: >
  Logistic growth in continuous time, dx = (x - x^2) dt + 0.3 x dW (Ito), stepped over dt = 0.1. The drift's
  x^2 raises the degree of every moment under the generator, so the moment ODE has no finite closure: the spec
  opts in to the normal closure at order 4 (central moments above 4 from the cumulants up to 4), and the step
  integrates the closed, nonlinear, moment ODE by RK4 (4 substeps per step unless `substeps:` says otherwise).
central: true
closure: {method: normal, order: 4}
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
states:
  x: {drift: x - x^2, diffusion: {W: 0.3*x}}
initial:
  x: {dist: gamma, shape: 100, scale: 0.005}
moments: [x, x^2]
outputs: {mean: [x], covariance: [x]}
