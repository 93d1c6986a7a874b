# yaml-language-server: $schema=../../docs/spec.schema.json
# The car of examples/jax_trajopt/car.yaml (the same dynamics, noise and start) with a polynomial chance
# constraint for round obstacles: the compiler adds the position's moments up to order 4 that E[g] and Var[g]
# need. trajopt.py plans around discs with it.
treeringc: 1
name: car_discs
description: Unicycle with acceleration and turn-rate inputs (dt = 0.25 s), Gaussian noise on both, disc obstacles.
constants: {dt: 0.25}
inputs: [u_a, u_w]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*u_a + w_v
  theta: theta + dt*u_w + w_theta
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.01}
  w_theta: {dist: normal, mean: 0, std: 0.01}
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  v: 1
  theta: {dist: normal, mean: 0, std: 0.01}
moments: [x, y, x*y, x^2, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
constraints:
  disc: {violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0", args: [ox, oy, r], description: "inside the disc"}
