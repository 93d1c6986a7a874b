treeringc: 1
name: bicycle_noisy
constants: {dt: 0.1, L: 2.5}
inputs: [v, delta]
states:
  x: x + dt*v*cos(theta) + dt*sqrt(v)*w2
  theta: theta + dt*v*tan(delta)/L + dt*v*w
disturbances:
  w: {dist: normal, mean: 0, std: 0.02}
  w2: {dist: normal, mean: 0, std: 0.1}
initial: {x: 0, theta: 0}
moments: [x, x^2]
