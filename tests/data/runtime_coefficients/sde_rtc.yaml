# An exactly discretised SDE whose drift and diffusion are run-time coefficients of the input u: A(u) holds
# tan(u), so the step is the run-time exponential, which computes the coefficients once per step for all of
# its Taylor terms (tests/test_runtime_coefficients_c.py).
treeringc: 1
name: sde_rtc
time: {continuous: true, dt: 0.1, discretise: exact}
constants: {s: 0.5}
wiener: [W]
inputs: [u]
states:
  x: {drift: -x + tan(u), diffusion: {W: s*sqrt(u)}}
initial: {x: 0.2}
moments: [x, x^2]
