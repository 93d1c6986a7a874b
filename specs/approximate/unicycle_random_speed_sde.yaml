# yaml-language-server: $schema=../../docs/spec.schema.json
treeringc: 1
name: unicycle_random_speed_sde
description: >
  A unicycle in continuous time whose heading rate reads its random speed: dx = v cos(theta) dt,
  dy = v sin(theta) dt, dv = 0.5 (1 - v) dt + 0.2 dW (Ornstein-Uhlenbeck), dtheta = 0.3 v dt, stepped over
  dt = 0.1. By Ito's formula d cos(theta) = -0.3 v sin(theta) dt, so the degree of the moments grows without
  bound and the moment ODE has no finite closure; no Taylor truncation is needed in continuous time (the
  lifted cos/sin stay exact), only the normal closure at order 4, integrated by RK4.
central: true
closure: {method: normal, order: 4}
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
states:
  x: {drift: v*cos(theta)}
  y: {drift: v*sin(theta)}
  v: {drift: 0.5*(1 - v), diffusion: {W: 0.2}}
  theta: {drift: 0.3*v}
initial:
  x: 0
  y: 0
  v: {dist: normal, mean: 1, std: 0.1}
  theta: {dist: normal, mean: 0, std: 0.1}
moments: [x, y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
