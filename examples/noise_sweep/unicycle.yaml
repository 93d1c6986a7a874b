# yaml-language-server: $schema=../../docs/spec.schema.json
# A unicycle whose time step, noise levels and heading bias are run-time parameters (examples/noise_sweep/sweep.py).
treeringc: 1
name: unicycle_sweep
parameters:
  dt: {default: 0.1, description: time step}
  sigma_v: {default: 0.05, description: speed noise (std per step)}
  sigma_th: {default: 0.02, description: heading noise (std per unit of time step)}
  bias: {default: 0.01, description: heading bias per step}
inputs: [u_v, u_theta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u_v + w_v
  theta: theta + dt*u_theta + bias + dt*w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: sigma_v}
  w_theta: {dist: normal, mean: 0, std: sigma_th}
initial:
  x: 0
  y: 0
  v: {dist: normal, mean: 1, std: 0.1}
  theta: {dist: normal, mean: 0, std: 0.01}
moments: [{order: 2, of: [x, y]}]
outputs: {mean: [x, y], covariance: [x, y]}
