"""The moment-system IR: what every backend reads, and the builders that make it.

`MomentSystem` (treeringc.ir.system) is a frozen description of the basis, its update terms, the initial
moments, parameters, constraints, coordinates and notes: the same data for every language. The builders
take the lifted system and its completion and give a `MomentSystem`; run-time programs (runtime) are the
closed forms evaluated by the generated code from inputs and parameters.
"""
from .system import MomentSystem, Term, build_ir  # noqa: F401
