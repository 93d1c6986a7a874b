# issue 17's third stress case: two angles (th, ph), two inputs inside cos/sin, cross terms,
# 228 moments (the issue's had 227).
# Fixed text (bench/bench_c_table.py compiles it straight-line and as tables).
treeringc: 1
name: stress3
inputs: [u, r]
states:
  x: x + 0.12*v*cos(th + 0.3*u) + 0.01*v*sin(ph)
  y: 0.98*y + 0.12*v*sin(ph + 0.2*r)
  v: 0.9*v + 0.1*r + w
  th: th + 0.05*u + e
  ph: ph + 0.1*r + w2
disturbances:
  w: {dist: normal, mean: 0.0, var: 0.01}
  e: {dist: normal, mean: 0.0, var: 0.001}
  w2: {dist: uniform, low: -0.1, high: 0.1}
initial:
  x: {dist: normal, mean: 1.0, var: 0.1}
  y: {dist: normal, mean: 0.0, var: 0.1}
  v: {dist: normal, mean: 0.5, var: 0.01}
  th: {dist: normal, mean: 0.3, var: 0.01}
  ph: {dist: normal, mean: -0.2, var: 0.02}
moments: [{order: 3, of: [x, y]}, x^2*y^2]
