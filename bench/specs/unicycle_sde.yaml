# The unicycle SDE of tests/test_sde_runtime_expm.py: the speed u_v multiplies cos/sin(theta) and the turn rate
# u_w rotates (cos, sin), so the drift matrix depends on the inputs and each exact step is an exponential taken
# at run time (bench/bench_jax.py --spec bench/specs/unicycle_sde.yaml).
treeringc: 1
name: unicycle_sde
time: {continuous: true, dt: 0.1, discretise: exact}
wiener: [W]
inputs: [u_v, u_w]
states:
  x: {drift: u_v*cos(theta)}
  y: {drift: u_v*sin(theta), diffusion: {W: 0.05}}
  theta: {drift: u_w + 0.1, diffusion: {W: 0.3}}
initial:
  x: {dist: normal, mean: 1, std: 0.1}
  y: 0
  theta: {dist: normal, mean: 0.2, std: 0.1}
moments: [{order: 2, of: [x, y]}]
outputs: {mean: [x, y], covariance: [x, y]}
