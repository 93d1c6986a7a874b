# yaml-language-server: $schema=../../docs/spec.schema.json
# A draining tank (Torricelli's law: the outflow grows with the square root of the level) with a noisy inflow:
# sqrt(h) of the random level has no finite moment closure. With the approximate closure it is a Taylor
# polynomial about the running mean, sqrt(mean(h)) + (h - mean(h))/(2 sqrt(mean(h))) + ..., whose coefficients
# are computed from the current mean before each step.
treeringc: 1
name: tank_torricelli
description: Euler-stepped tank level h with inflow q and outflow c*sqrt(h), the inflow noisy.
central: true
closure: {method: normal, order: 4}
constants: {dt: 0.1, c: 1}
inputs: [q]
states:
  h: h + dt*(q - c*sqrt(h)) + w
disturbances:
  w: {dist: normal, std: 0.1}
initial:
  h: {dist: normal, mean: 1, std: 0.15}
moments: [h, h^2]
outputs: {mean: [h], covariance: [h]}
