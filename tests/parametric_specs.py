"""Specs with run-time parameters used by the parameter tests, and the same specs with the parameters
substituted as constants (the independent reference: that path folds everything at compile time)."""
from __future__ import annotations

import re
from typing import Dict

# A Dubins car: heading noise sigma_th inside cos/sin, speed noise level, time step, an initial uniform law
# whose width is a parameter, an input scaled by the time step inside cos/sin and a phase offset parameter.
CAR = """
treeringc: 1
name: pcar
parameters:
  dt: {default: 0.1, description: time step}
  sigma_th: 0.05
  sigma_v: {default: 0.02}
  v_max: 1.2
  phi: 0.01
inputs: [u_theta]
states:
  x: x + dt*v*cos(theta + phi)
  y: y + dt*v*sin(theta)
  v: v + sigma_v*w_v
  theta: theta + dt*u_theta + sigma_th*w_theta
disturbances:
  w_v: {dist: normal, std: 1}
  w_theta: {dist: normal, mean: 0, std: 1}
initial:
  x: 0
  y: 0
  v: {dist: uniform, low: 0.8, high: v_max}
  theta: {dist: normal, mean: 0.1, std: sigma_th}
moments: [x, y, x^2, y^2, x*y]
"""

# Every law family with parameters in its own keys, polynomially.
FAMILIES = """
treeringc: 1
name: pfamilies
parameters:
  a: 0.9
  mu: 0.1
  s: 0.2
  lo: -0.3
  hi: 0.5
  al: 2
  be: 5
  k: 1.5
  sc: 0.3
  r: 4
  l: 0.05
  b: 0.1
  p: 0.3
  v1: 0.2
  c0: 0.01
parameters_end: true
states:
  x: a*x + w_n + w_u + w_b
  y: a*y + w_g + w_e + w_l + w_d + w_p + x*w_n
disturbances:
  w_n: {dist: normal, mean: mu, std: s}
  w_u: {dist: uniform, low: lo, high: hi}
  w_b: {dist: beta, alpha: al, beta: be}
  w_g: {dist: gamma, shape: k, scale: sc}
  w_e: {dist: exponential, rate: r}
  w_l: {dist: laplace, loc: l, scale: b}
  w_d: {dist: discrete, values: [-0.1, 0, v1], probs: [p, 0.5, 0.5 - p]}
  w_p: c0
initial:
  x: {dist: normal, mean: mu, std: s}
  y: {dist: gamma, shape: k, scale: sc}
moments: [{order: 3, of: [x, y]}]
"""

# Trigonometric moments of parametric laws: frequencies and spreads as parameters (closed forms with exp,
# atan, sinc), including E[w^k cos(l w)] mixed moments (normal, gamma, laplace, discrete, point).
TRIG = """
treeringc: 1
name: ptrig
parameters:
  s: 0.3
  f: 1.5
  k: 2.5
  sc: 0.2
  b: 0.25
  h: 0.4
  q: 0.6
  z: 0.7
states:
  x: x + cos(theta) + w_n*cos(phi)
  y: y + sin(phi) + w_g*sin(theta)
  theta: theta + w_n + f*w_g + w_u
  phi: phi + 2*w_l + w_d + f*w_n
disturbances:
  w_n: {dist: normal, mean: 0, std: s}
  w_g: {dist: gamma, shape: k, scale: sc}
  w_u: {dist: uniform, low: -h, high: h}
  w_l: {dist: laplace, loc: 0, scale: b}
  w_d: {dist: discrete, values: [0, z], probs: [q, 1 - q]}
initial:
  x: 0
  y: 0
  theta: {dist: uniform, low: -h, high: h}
  phi: 0.2
moments: [x, y, x^2, y^2, x*y]
"""

# Exponential and point laws in an angle, a parameter in a division and the unreduced form.
MISC = """
treeringc: 1
name: pmisc
parameters:
  tau: 2.0
  r: 3
  c: 0.2
  g: 0.5
inputs: [u]
states:
  x: x - x/tau + g*u + w_e
  theta: theta + c + w_e/2 + g*u
  z: z + c*cos(theta) + w_p
disturbances:
  w_e: {dist: exponential, rate: r}
  w_p: c
initial:
  x: {dist: exponential, rate: r}
  theta: {dist: point, value: c}
  z: 1
moments: [x, x^2, z, z^2, x*z]
form: unreduced
"""

SPECS = {"car": CAR, "families": FAMILIES.replace("parameters_end: true\n", ""), "trig": TRIG, "misc": MISC}


def defaults(text: str) -> Dict[str, float]:
    from conftest import system_of
    return {p.name: p.default for p in system_of(text).parameters}


def substituted(text: str, values: Dict[str, float]) -> str:
    """The spec with its `parameters:` section turned into `constants:` holding `values` exactly (each float
    written as its shortest repr, which the loader reads as that exact decimal)."""
    lines = text.strip("\n").split("\n")
    start = lines.index("parameters:")
    end = start + 1
    while end < len(lines) and lines[end].startswith("  "):
        end += 1
    constants = ["constants:"] + [f"  {name}: {float(value)!r}" for name, value in values.items()]
    return "\n".join(lines[:start] + constants + lines[end:]) + "\n"
