# issue 17's first stress case: a 5-state system (x, y, v, s polynomial, th an angle) with one
# input inside cos/sin (cos(th + 0.3*u)) and cross terms (v <-> s), 82 moments (the issue's had 88).
# Fixed text (bench/bench_c_table.py compiles it straight-line and as tables).
treeringc: 1
name: stress1
inputs: [u]
states:
  x: x + 0.12*v*cos(th + 0.3*u)
  y: 0.98*y + 0.12*v*sin(th + 0.3*u) + 0.03*s
  v: 0.9*v + 0.07*s + w
  th: th + 0.02 + e
  s: 0.8*s + 0.1*v + w2
disturbances:
  w: {dist: normal, mean: 0.0, var: 0.01}
  e: {dist: normal, mean: 0.0, var: 0.001}
  w2: {dist: uniform, low: -0.1, high: 0.1}
initial:
  x: {dist: normal, mean: 1.0, var: 0.1}
  y: {dist: normal, mean: 0.0, var: 0.1}
  v: {dist: normal, mean: 0.5, var: 0.01}
  th: {dist: normal, mean: 0.3, var: 0.01}
  s: {dist: normal, mean: 0.0, var: 0.01}
moments: [{order: 2, of: [x, y, v]}, x^3, y^3]
