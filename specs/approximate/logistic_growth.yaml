treeringc: 1
name: logistic_growth
description: >
  Logistic growth x' = x + dt*r*x*(1 - x/k) with additive process noise (r = 1, k = 1, dt = 0.1): no finite
  exact closure (x^2 raises the degree of every moment of x), so it opts in to the normal closure at order 4.
central: true
closure: {method: normal, order: 4}
states:
  x: x + 0.1*x*(1 - x) + w
disturbances:
  w: {dist: normal, std: 0.02}
initial:
  x: {dist: normal, mean: 0.3, std: 0.03}
moments: [x, x^2]
outputs: {mean: [x], covariance: [x]}
