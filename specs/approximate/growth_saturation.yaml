# yaml-language-server: $schema=../../docs/spec.schema.json
# A level pulled up by a saturating source 2*exp(-x/2) and decaying by 0.8 per step, with noise: exp of the random
# state has no finite moment closure. With the approximate closure it is a Taylor polynomial about the running
# mean, exp(-mean(x)/2) (1 - (x - mean(x))/2 + (x - mean(x))^2/8 - ...), whose coefficients are computed from the
# current mean before each step. Started below its equilibrium (about 2.7), where the exponential bends most.
treeringc: 1
name: growth_saturation
description: A level with a saturating exponential source and a linear decay, started low, with additive noise.
central: true
closure: {method: normal, order: 4}
states:
  x: 0.8*x + 2*exp(-0.5*x) + w
disturbances:
  w: {dist: normal, std: 0.2}
initial:
  x: {dist: normal, mean: 0, std: 0.5}
moments: [x, x^2]
outputs: {mean: [x], covariance: [x]}
