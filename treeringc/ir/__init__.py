"""The moment-system IR: what every backend reads, and the builders that make it.

Takes the lifted system and its completion (treeringc.algebra); gives a `MomentSystem`, a frozen description
of the basis, its update terms, the initial moments, parameters, constraints, coordinates and notes: the same
data for every language.
  types        the IR's data (MomentSystem, Term, InputAtom, InitialState/Unit/Group, GaussianStart, ...)
  runtime      run-time programs: closed forms the generated code evaluates from inputs and parameters
  step         the step's atoms and terms, folded to floats
  parameters   the step of a spec with run-time parameters (prepared atoms, parameter checks)
  initial      initial moments: laws, joint laws, points, the normal start
  constraints  E[g] and E[g^2] (raw) or Var[g] (central) of each constraint over the basis
  continuous   a continuous-time spec's run-time exponential and notes
  closure      the label of an approximate closure (`closure_info`)
  build        the assembly (`build_ir`)
"""
from .build import build_ir
from .closure import closure_info, closure_program
from .continuous import runtime_exponential, time_notes
from .runtime import EMPTY, RuntimeProgram, runtime_program
from .step import float_terms
from .types import (ClosureInfo, ConstraintMoments, GaussianStart, InitialGroup, InitialState, InitialUnit, InputAtom,
                    Integrator, MomentSystem, ParameterCheck, ParameterInfo, RuntimeAtom, RuntimeExponential, Term,
                    central_zero)

__all__ = ["ClosureInfo", "closure_info", "closure_program", "ConstraintMoments", "EMPTY", "GaussianStart", "InitialGroup", "InitialState", "InitialUnit", "InputAtom", "Integrator",
           "MomentSystem", "ParameterCheck", "ParameterInfo", "RuntimeAtom", "RuntimeExponential", "RuntimeProgram",
           "Term", "build_ir", "central_zero", "float_terms", "runtime_exponential", "runtime_program",
           "time_notes"]
