# yaml-language-server: $schema=../docs/spec.schema.json
# The kinematic bicycle (rear-axle reference point) driven by a commanded speed and steering angle: the
# heading rate v*tan(delta)/L and the steering noise scaled by the speed are run-time coefficients, known
# numbers when the step runs, so the moments stay exact.
treeringc: 1
name: bicycle
description: Kinematic bicycle with commanded speed and steering, speed-scaled steering noise, a disc obstacle.
constants: {dt: 0.1, L: 2.7}
inputs: [v, delta]
states:
  x: x + dt*v*(1 + w_v)*cos(theta)
  y: y + dt*v*(1 + w_v)*sin(theta)
  theta: theta + dt*v*tan(delta)/L + dt*v*w_steer/L
disturbances:
  w_v: {dist: normal, mean: 0, std: 0.05}          # relative speed error
  w_steer: {dist: normal, mean: 0, std: 0.03}      # steering angle error (rad), scaled by v/L
initial:
  pose: {dist: mvnormal, of: [x, y, theta], mean: [0, 0, 0],
         cov: [[0.01, 0.002, 0], [0.002, 0.01, 0], [0, 0, 0.0004]]}
moments: [x, y, x^2, x*y, y^2]
outputs: {mean: [x, y], covariance: [x, y]}
constraints:
  disc:
    violated_if: "r^2 - (x - ox)^2 - (y - oy)^2 > 0"
    args: [ox, oy, r]
    description: the car's reference point inside a disc obstacle of radius r at (ox, oy)
