treeringc: 1
name: bicycle_inputs
constants: {dt: 0.1, L: 2.5}
inputs: [v, delta]
states:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  theta: theta + dt*v*tan(delta)/L + w
disturbances:
  w: {dist: normal, mean: 0, std: 0.02}
initial: {x: 0, y: 0, theta: 0}
moments: [x, y, x^2, y^2, x*y]
