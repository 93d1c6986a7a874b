# yaml-language-server: $schema=../../docs/spec.schema.json
# The kinematic bicycle with its speed a random state (a noisy speed loop, not a commanded input): the heading
# increment dt*v*tan(delta)/L then depends on a random state, which no finite moment set closes exactly. It
# opts in to the normal closure at order 4; cos/sin of the increment are Taylor polynomials (the heading
# itself stays exact through its cos/sin).
treeringc: 1
name: bicycle_random_speed
description: Kinematic bicycle whose speed is a noisy state tracking a commanded speed; steering commanded.
central: true
closure: {method: normal, order: 4}
constants: {dt: 0.1, L: 2.7}
inputs: [v_ref, delta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  theta: theta + dt*v*tan(delta)/L
  v: v + 0.2*(v_ref - v) + w_v
disturbances:
  w_v: {dist: normal, std: 0.3}
initial:
  x: 0
  y: 0
  theta: {dist: normal, mean: 0, std: 0.02}
  v: {dist: normal, mean: 5, std: 1}
moments: [x, y, x^2, x*y, y^2]
outputs: {mean: [x, y, v], covariance: [x, y, v]}
