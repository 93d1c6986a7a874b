treeringc: 1
name: unicycle_curvature
constants: {dt: 0.1}
inputs: [speed, kappa]
parameters: {s: 0.05}
states:
  x: x + dt*speed*cos(theta)
  y: y + dt*speed*sin(theta)
  theta: theta + dt*speed*kappa + dt*speed*w
disturbances:
  w: {dist: normal, mean: 0, std: s}
initial: {x: 0, y: 0, theta: {dist: normal, mean: 0, std: 0.01}}
moments: [x, y, x^2, y^2, x*y]
