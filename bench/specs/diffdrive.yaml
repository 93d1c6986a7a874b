# A differential-drive robot whose wheel speeds are random each step (the second family of bench_compile.py,
# which replaces the `moments:` line by {order: k, of: [x, y]}).
treeringc: 1
name: diffdrive
description: >
  Differential-drive robot, time step 0.1 s, wheel base 0.5 m: each step the wheel speeds w_r, w_l are
  drawn afresh, the position advances by their mean along the heading and the heading turns by their
  difference over the wheel base.
states:
  x: x + 0.05*(w_r + w_l)*cos(theta)
  y: y + 0.05*(w_r + w_l)*sin(theta)
  theta: theta + 0.2*(w_r - w_l)
disturbances:
  w_r: {dist: normal, mean: 1, var: 0.01}
  w_l: {dist: normal, mean: 0.9, var: 0.01}
initial:
  x: 0
  y: 0
  theta: {dist: normal, mean: 0, std: 0.05}
moments: [{order: 2, of: [x, y]}]
outputs: {mean: [x, y], covariance: [x, y]}
