# An exactly discretised SDE with run-time coefficients of the input u: A(u) holds u, the forcing b(u) holds
# tan(u) and sqrt(u), so the step is the run-time exponential, which computes the coefficients once per step
# for all of its Taylor terms (tests/test_runtime_coefficients_c.py). A coefficient such as tan(u) multiplying
# moments in A is refused: the substeps are chosen from a bound of ||A(u)|| in |u|.
treeringc: 1
name: sde_rtc
time: {continuous: true, dt: 0.1, discretise: exact}
constants: {s: 0.5}
wiener: [W]
inputs: [u]
states:
  x: {drift: -u*x + tan(u) + s*sqrt(u), diffusion: {W: s}}
initial: {x: 0.2}
moments: [x]
