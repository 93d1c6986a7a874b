# A kinematic bicycle driven by its speed v and steering angle delta (inputs): the heading turns by
# dt*v*tan(delta)/L, its noise scales with the speed (a disturbance at an input-dependent frequency) and the
# position noise with sqrt(v). Every input-dependent coefficient is a run-time coefficient
# (tests/test_runtime_coefficients_c.py).
treeringc: 1
name: bike_rtc
constants: {dt: 0.1, L: 2.5}
inputs: [v, delta]
states:
  x: x + dt*v*cos(theta) + dt*sqrt(v)*w2
  y: y + dt*v*sin(theta)
  theta: theta + dt*v*tan(delta)/L + dt*v*w
disturbances:
  w: {dist: normal, mean: 0, std: 0.05}
  w2: {dist: normal, mean: 0, std: 0.1}
initial:
  x: {dist: normal, mean: 0, std: 0.1}
  y: 0
  theta: {dist: normal, mean: 0.1, std: 0.05}
moments: [x, y, x^2, y^2, x*y]
