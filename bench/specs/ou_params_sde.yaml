# The Ornstein-Uhlenbeck pair of tests/test_sde_parameters.py: dX = -k X dt + 0.5 dW1, dY = (X - c Y) dt + s dW2,
# A(p) reads the parameters k and c alone, so the run-time exponential is taken once per call
# (bench/bench_jax_exponential.py).
treeringc: 1
name: ou_params_sde
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W1, W2]
parameters:
  k: 1.2
  c: 0.7
  s: 0.3
states:
  x: {drift: -k*x, diffusion: {W1: 0.5}}
  y: {drift: x - c*y, diffusion: {W2: s}}
initial:
  x: 1.0
  y: -0.5
moments: [{order: 2, of: [x, y]}]
