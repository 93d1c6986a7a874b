# yaml-language-server: $schema=../../docs/spec.schema.json
# A planar quadrotor whose pitch phi moves with a random angular-rate state om (a noisy, damped rate loop):
# phi: phi + dt*om depends on a random state, which no finite moment set closes exactly. The thrust acts
# through sin/cos(phi). It opts in to the normal closure at order 4; cos/sin of the pitch increment are expanded
# about its running mean, Taylor polynomials in its deviation (the pitch itself stays exact through its cos/sin).
treeringc: 1
name: planar_quadrotor
description: Planar quadrotor, thrust T through the pitch phi, pitch rate om a damped noisy state.
central: true
closure: {method: normal, order: 4}
constants: {dt: 0.05, g: 9.81}
inputs: [T]
states:
  x: x + dt*vx
  z: z + dt*vz
  vx: vx - dt*T*sin(phi)
  vz: vz + dt*(T*cos(phi) - g)
  phi: phi + dt*om
  om: 0.9*om + w
disturbances:
  w: {dist: normal, std: 0.05}
initial:
  x: 0
  z: 0
  vx: 0
  vz: 0
  phi: {dist: normal, mean: 0, std: 0.02}
  om: 0
moments: [x, z, x^2, x*z, z^2]
outputs: {mean: [x, z], covariance: [x, z]}
