# Edge cases for the C/C++ backends: no update reads a moment (only the input and the disturbance enter),
# a declared state that no moment needs, and no angles (no math library).
treeringc: 1
name: edge
inputs: [k]
states:
  v: w_v + k
  z: 0.5*z
disturbances:
  w_v: {dist: normal, mean: 0.0, var: 1.0}
initial:
  v: 0
moments: [v, v^2]
