# yaml-language-server: $schema=../docs/spec.schema.json
# The car of the paper in continuous time: a heading that diffuses (Brownian motion with drift) and a speed
# that is a random walk, discretised exactly over dt (the step is the flow of the exact moment ODE).
treeringc: 1
name: car_sde
description: >
  Car with heading diffusion: dx = v cos(theta) dt, dy = v sin(theta) dt, dv = 0.05 dW_v,
  dtheta = omega dt + 0.2 dW_theta (Ito), stepped exactly over dt = 0.1.
constants: {omega: 0.3}
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W_v, W_theta]
states:
  x: {drift: v*cos(theta)}
  y: {drift: v*sin(theta)}
  v: {diffusion: {W_v: 0.05}}
  theta: {drift: omega, diffusion: {W_theta: 0.2}}
initial:
  x: 0
  y: 0
  v: {dist: normal, mean: 1, std: 0.05}
  theta: {dist: normal, mean: 0, std: 0.05}
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
