treeringc: 1
name: logistic_gamma
description: >
  Logistic growth with multiplicative noise, x' = x*(1 + 0.1*(1 - x))*w with w a gamma law of mean 1 and
  std 0.05 (the model of logistic_lognormal.yaml): a positive state (gamma start, gamma noise), so the gamma
  closure applies. No finite exact closure exists (x^2 raises the degree of every moment), so it opts in to
  the gamma closure at order 4: central moments above 4 are those of the gamma law with the current mean and
  variance (shape mean^2/Var, scale Var/mean).
central: true
closure: {method: gamma, order: 4}
states:
  x: x*(1.1 - 0.1*x)*w
disturbances:
  w: {dist: gamma, shape: 400, scale: 0.0025}
initial:
  x: {dist: gamma, shape: 100, scale: 0.003}
moments: [x, x^2]
outputs: {mean: [x], covariance: [x]}
