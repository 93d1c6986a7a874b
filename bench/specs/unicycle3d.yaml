# A 3-D unicycle (heading psi, pitch phi, speed v with random increments), a third family for
# bench_compile.py, which replaces the `moments:` line by {order: k, of: [x, y, z]}.
treeringc: 1
name: unicycle3d
description: >
  3-D unicycle: the position advances by the speed along the direction given by heading psi and pitch phi;
  speed, heading and pitch take random increments each step.
states:
  x: x + v*cos(psi)*cos(phi)
  y: y + v*sin(psi)*cos(phi)
  z: z + v*sin(phi)
  v: v + w_v
  psi: psi + w_psi
  phi: phi + w_phi
disturbances:
  w_v: {dist: beta, alpha: 10, beta: 1000}
  w_psi: {dist: normal, mean: 0.02, var: 0.01}
  w_phi: {dist: normal, mean: 0, var: 0.001}
initial:
  x: 0
  y: 0
  z: 0
  v: 1
  psi: {dist: normal, mean: 0, std: 0.01}
  phi: 0
moments: [{order: 2, of: [x, y, z]}]
outputs: {mean: [x, y, z], covariance: [x, y, z]}
