treeringc: 1
name: blowup
states:
  x: x^2 + w
disturbances:
  # a small bounded noise: with huge budgets the compile keeps working for minutes (the chain's coefficients
  # stay inside the range of a double), which the interruption tests need
  w: {dist: uniform, low: -0.01, high: 0.01}
initial:
  x: 0
moments: [x]
