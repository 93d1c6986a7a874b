# A linear Gaussian chain with an additive input, every moment up to order 3 (tests/test_c_table.py).
treeringc: 1
name: linear
inputs: [f]
states:
  p: p + 0.1*q + 0.005*f + w1
  q: 0.98*q + 0.1*a + w2
  a: 0.9*a + 0.1*f + w3
disturbances:
  w1: {dist: normal, mean: 0, var: 0.0001}
  w2: {dist: normal, mean: 0.01, var: 0.0025}
  w3: {dist: normal, mean: 0, var: 0.01}
initial:
  p: {dist: normal, mean: 0, std: 1}
  q: {dist: normal, mean: 2, std: 0.5}
  a: {dist: normal, mean: 0, std: 0.1}
moments: [{order: 3, of: [p, q, a]}]
