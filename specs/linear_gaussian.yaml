# yaml-language-server: $schema=../docs/spec.schema.json
# A linear Gaussian system with an input: its mean and covariance follow the Kalman prediction
# recursion exactly, which the tests check.
treeringc: 1
name: linear
description: Double integrator with a force input and Gaussian process noise.
constants: {dt: 0.1}
inputs: [force]
states:
  pos: pos + dt*vel + 0.5*dt^2*force + w_pos
  vel: 0.98*vel + dt*force + w_vel
disturbances:
  w_pos: {dist: normal, mean: 0, var: 0.0001}
  w_vel: {dist: normal, mean: 0.01, std: 0.05}
initial:
  pos: {dist: normal, mean: 0, std: 1}
  vel: {dist: normal, mean: 2, std: 0.5}
dependent: [[pos, vel]]
moments: [{order: 2, of: [pos, vel]}]
outputs: {mean: [pos, vel], covariance: [pos, vel]}
