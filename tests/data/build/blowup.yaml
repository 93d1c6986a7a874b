treeringc: 1
name: blowup
states:
  x: x^2 + w
disturbances:
  w: {dist: normal, mean: 0, var: 1}
initial:
  x: 0
moments: [x]
