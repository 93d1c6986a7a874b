treeringc: 1
name: duffing
description: >
  A damped Duffing oscillator x'' = -c*x' - x - x^3 with a noisy force, Euler-stepped with dt = 0.05: the cubic
  spring has no finite exact closure, so it opts in to the normal closure at order 4.
central: true
closure: {method: normal, order: 4}
states:
  x: x + 0.05*v
  v: v + 0.05*(-0.2*v - x - x^3) + w
disturbances:
  w: {dist: normal, std: 0.02}
initial:
  x: {dist: normal, mean: 1, std: 0.1}
  v: {dist: normal, mean: 0, std: 0.1}
moments: [{order: 2, of: [x, v]}]
outputs: {mean: [x, v], covariance: [x, v]}
