# yaml-language-server: $schema=../docs/spec.schema.json
# A unicycle commanded by speed and path curvature: the heading increment dt*speed*kappa is a product of
# inputs, and the curvature noise enters at the frequency dt*speed, so E[cos(dt*speed*w)] is the normal
# characteristic function at a run-time argument.
treeringc: 1
name: unicycle_curvature
description: Unicycle with speed and curvature inputs; curvature noise scaled by the speed.
inputs: [speed, kappa]
constants: {dt: 0.1, sigma_kappa: 0.05}     # sigma_kappa: the standard deviation of the curvature error (1/m)
states:
  x: x + dt*speed*cos(theta)
  y: y + dt*speed*sin(theta)
  theta: theta + dt*speed*kappa + dt*speed*w
disturbances:
  w: {dist: normal, mean: 0, std: sigma_kappa}
initial: {x: 0, y: 0, theta: {dist: normal, mean: 0, std: 0.01}}
moments: [x, y, x^2, x*y, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
