# bike_rtc.yaml with its wheelbase L and noise level s as run-time parameters: the run-time coefficients
# then read inputs and parameters (tests/test_runtime_coefficients_c.py).
treeringc: 1
name: bike_rtc_params
constants: {dt: 0.1}
parameters:
  L: 2.5
  s: 0.05
inputs: [v, delta]
states:
  x: x + dt*v*cos(theta) + dt*sqrt(v)*w2
  theta: theta + dt*v*tan(delta)/L + dt*v*s*w
disturbances:
  w: {dist: normal, mean: 0, std: 1}
  w2: {dist: normal, mean: 0, std: 0.1}
initial:
  x: 0
  theta: {dist: normal, mean: 0.1, std: 0.05}
moments: [x, x^2]
