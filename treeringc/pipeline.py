"""The compiler as an ordered sequence of passes: spec -> lifted system -> dependence -> constraint moments ->
law moments -> TreeRing completion -> IR -> rendered files.

Each pass is a pure function from one `Compilation` (the frozen state of a compilation: what the spec and the
options ask for, and what the passes before have made) to the next. `build_system` runs DISCRETE_PASSES for a
discrete spec (or the Euler-Maruyama step the spec reader wrote for a continuous one) and EXACT_SDE_PASSES for
`discretise: exact`. The passes call the phases' packages: algebra (lifting, dependence, constraints, central
coordinates, TreeRing, the SDE generator), laws (moment values), ir (the assembly); backends render the IR.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Optional, Tuple

from . import budget
from .algebra.approximate import POSITIVE_METHODS, ClosureRule, negative_state
from .algebra.central import CentralAlgebra, central_shape
from .algebra.closure import growth_witness
from .algebra.closure_sde import DEFAULT_SUBSTEPS, closed_moment_ode, closes_exactly as sde_closes_exactly
from .algebra.central_exact import central_exact_step, closed_requests
from .algebra.constraints import Constraints, lift_constraints, with_constraint_moments
from .algebra.dependence import Dependence, infer_dependence
from .algebra.generator import MomentODE, exact_step, inputs_in_matrix, matrix_reads, moment_ode
from .algebra.lift import LiftedSDE, LiftedSystem, lift, lift_sde
from .algebra.treering import Completion, Shape, complete
from .backends.render import GeneratedFile, render
from .errors import CentralUnavailable, NoClosureError, SpecError
from .frontend.spec import Spec, load_spec
from .ir import (Integrator, MomentSystem, build_ir, closure_info, closure_program, float_terms, runtime_exponential,
                 time_notes)
from .ir.continuous import integrated_notes
from .ir.continuous import UnboundedMatrix
from .ir.validate import check_finite
from .laws.moment_values import DisturbanceMoments, centred_moments, disturbance_moments
from .options import Options

__all__ = ["Options", "build_system", "compile_loaded", "compile_spec"]

Progress = Optional[Callable[[int, int], None]]


@dataclass(frozen=True)
class Compilation:
    """What the spec and options ask for, and what each pass has made so far (None: not yet, or not made
    on this path)."""

    spec: Spec
    options: Options
    progress: Progress
    started: float                  # time.monotonic() at the start: --max-seconds covers lifting and TreeRing
    central: bool                   # central coordinates: the options', else the spec's, else where available
    form: str                       # the basis's form ("unreduced" for an exact step: see EXACT_SDE_PASSES)
    exact: bool                     # continuous time, discretised exactly
    lifted: Optional[LiftedSystem] = None
    sde: Optional[LiftedSDE] = None            # exact: the lifted SDE, whose `lifted` is `lifted`
    dependence: Optional[Dependence] = None
    constraints: Optional[Constraints] = None
    values: Optional[DisturbanceMoments] = None
    shape: Optional[Shape] = None              # central coordinates: the shape TreeRing completes in
    ode: Optional[MomentODE] = None            # exact: the moment ODE dm/dt = A(u) m + b(u)
    step: str = ""                             # exact: "compile time", "run time" (inputs inside A), "central" or
                                               # "integrated" (an approximate closure: INTEGRATED_SDE_PASSES)
    completion: Optional[Completion] = None
    system: Optional[MomentSystem] = None
    compile_notes: Tuple[str, ...] = ()        # what `compile` says after a successful run
    closes_exactly: bool = False               # a `closure:` setting the system does not need

    @classmethod
    def start(cls, spec: Spec, options: Options, progress: Progress) -> "Compilation":
        exact = spec.time is not None and spec.time.discretise == "exact"
        started = budget.started()
        return cls(spec, options, progress, time.monotonic() if started is None else started,
                   _central_said(spec, options) is not False, "unreduced" if exact else options.form or spec.form,
                   exact)

    def with_lifted(self, lifted: LiftedSystem) -> "Compilation":
        """The state with a new lifted system (and the SDE over it, on the exact path)."""
        return replace(self, lifted=lifted, sde=None if self.sde is None else replace(self.sde, lifted=lifted))


# --- the passes of both paths --------------------------------------------------------------------------

def find_dependence(state: Compilation) -> Compilation:
    return replace(state, dependence=infer_dependence(state.lifted))


def add_constraint_moments(state: Compilation) -> Compilation:
    """The moments the constraints' E[g] and E[g^2] (central: Var[g]) read join the requests."""
    lifted, constraints = with_constraint_moments(state.lifted, state.dependence, state.form,
                                                  lift_constraints(state.lifted), state.central)
    return replace(state.with_lifted(lifted), constraints=constraints)


def check_request_size(state: Compilation) -> Compilation:
    """A spec that itself asks for more moments than --max-moments is told so, not "no finite closure"."""
    requested = {}
    for request in state.lifted.requests:
        requested.setdefault(request.exponents, request.location)
    limit = state.options.budget.max_moments
    if len(requested) > limit:
        first = next(iter(requested.values()))
        raise NoClosureError(first, f"the spec requests {len(requested)} moments, more than the limit of {limit}",
                             "raise the limit with --max-moments (the closure has at least as many moments)")
    return state


def compute_law_moments(state: Compilation) -> Compilation:
    return replace(state, values=disturbance_moments(state.lifted))


def assemble_ir(state: Compilation) -> Compilation:
    system = build_ir(state.lifted, state.completion, state.values, state.constraints, state.dependence)
    return replace(state, system=replace(system, compile_notes=state.compile_notes))     # build_ir makes none


# --- discrete time -----------------------------------------------------------------------------------

def lift_discrete(state: Compilation) -> Compilation:
    return replace(state, lifted=lift(state.spec, state.started + state.options.budget.max_seconds))


def plan_central_shape(state: Compilation) -> Compilation:
    if not state.central:
        return state
    values = centred_moments(state.values)     # disturbances enter as E[w] + (w - E[w])
    return replace(state, values=values, shape=central_shape(state.lifted, state.dependence, values, state.form))


def plan_closure(state: Compilation) -> Compilation:
    """An approximate `closure:` (algebra/approximate.py): refused where it cannot apply; unused when the
    updates admit degree weights (closure.growth_witness finds none: the exact basis is finite); otherwise
    TreeRing closes the central moments above the order as the method says."""
    closure = state.spec.closure
    if closure is None:
        return state
    if closure.method in POSITIVE_METHODS:
        negative = negative_state(state.spec)
        if negative is not None:
            raise SpecError(negative[0], f"the {closure.method} closure needs positive states: {negative[1]}",
                            "use method: normal or zero, which apply to states of any sign")
    expands = bool(state.lifted.smooth)     # expansions about the running mean are approximate however it closes
    if not expands and (sde_closes_exactly(state.sde) if state.exact else growth_witness(state.lifted) is None):
        return replace(state, closes_exactly=True)
    if not state.central:
        raise SpecError(closure.location, "an approximate closure works in central coordinates, and this "
                        "compile is in raw coordinates", "central coordinates are the default: drop `central: "
                        "false` from the spec (and do not pass --raw): the closure replaces central moments "
                        "above its order")
    if state.exact:     # the closed moment ODE, integrated (INTEGRATED_SDE_PASSES)
        return replace(state, step="integrated")
    rule = ClosureRule(closure.method, closure.order, (r.exponents for r in state.lifted.requests),
                       CentralAlgebra(state.dependence, state.form).central_factors, state.lifted.smooth,
                       state.lifted.names)
    return replace(state, shape=replace(state.shape, approximate=rule))


def label_closure(state: Compilation) -> Compilation:
    """The IR says what the closure did (ir/closure.py): every backend, `basis` and `verify` read it."""
    closure = state.spec.closure
    if closure is None:
        return state
    info = closure_info(closure, state.completion, state.lifted.names, state.closes_exactly, state.lifted.truncations)
    note = f"{closure.location}: note: {info.summary}"      # an approximation is never silent
    derived, program = closure_program(state.completion, CentralAlgebra(state.dependence, state.form).central_factors,
                                       state.lifted.names, state.lifted.smooth)
    return replace(state, system=replace(state.system, closure=replace(info, derived=derived),
                                         derived_moments=tuple(name for name, _ in derived), closure_program=program,
                                         compile_notes=state.system.compile_notes + (note,)))


def run_treering(state: Compilation) -> Compilation:
    return replace(state, completion=complete(state.lifted, state.dependence, state.values, state.form,
                                              state.options.budget, state.progress, state.shape, state.started))


def note_time_step(state: Compilation) -> Compilation:
    """A continuous-time spec's Euler-Maruyama step says what it approximates."""
    spec = state.spec
    if spec.time is None:
        return state
    return replace(state, system=replace(state.system, notes=time_notes(spec, spec.time.discretise),
                                         time_step=float(spec.time.dt)))


DISCRETE_PASSES = (lift_discrete, find_dependence, add_constraint_moments, compute_law_moments, check_request_size,
                   plan_central_shape, plan_closure, run_treering, assemble_ir, note_time_step, label_closure)


# --- continuous time, discretised exactly --------------------------------------------------------------
# Lift the SDE, complete the moment ODE under the generator, take its flow over dt. The basis is unreduced:
# a product of moments would make the moment ODE nonlinear (the dependence is only read by the constraints).
# In central coordinates the flow is composed with the conversions (treeringc/algebra/central_exact.py).

def lift_continuous(state: Compilation) -> Compilation:
    sde = lift_sde(state.spec)
    return replace(state, sde=sde, lifted=sde.lifted)


def derive_moment_ode(state: Compilation) -> Compilation:
    return replace(state, ode=moment_ode(state.sde, state.options.budget, state.progress))


def close_central_requests(state: Compilation) -> Compilation:
    """Central coordinates: the conversions need every sub-monomial, with its own rows."""
    closed = closed_requests(state.sde, state.ode.basis) if state.central else None
    if closed is None:
        return state
    return replace(state, sde=closed, lifted=closed.lifted,
                   ode=moment_ode(closed, state.options.budget, state.progress))


def take_exact_step(state: Compilation) -> Compilation:
    """The flow over dt: the matrix exponential at compile time (composed with the conversions in central
    coordinates), or, when inputs or parameters multiply moments in the moment ODE, A(u, p) m + b(u, p) for a
    run-time exponential (the updates hold the whole moment ODE until note_exact_flow splits it)."""
    spec, sde, ode = state.spec, state.sde, state.ode
    if state.central:
        if inputs_in_matrix(sde, ode):
            raise CentralUnavailable(spec.time.location, "central coordinates are not available with "
                                     f"`discretise: exact` when {' and '.join(matrix_reads(sde, ode))} multiply "
                                     "moments in the moment ODE",
                                     "the exponential is then taken at run time, where the offsets would not "
                                     "cancel; use --raw (or central: false), or discretise: euler-maruyama")
        completion = central_exact_step(exact_step(sde, ode, spec.time.dt), state.dependence,   # b(u, p)'s powers
                                        len(sde.lifted.input_atoms) + len(sde.lifted.parameter_atoms))
        return replace(state, step="central", completion=completion)
    if inputs_in_matrix(sde, ode):
        completion = Completion("unreduced", ode.basis, ode.parents, ode.rhs, ())
        return replace(state, step="run time", completion=completion)
    return replace(state, step="compile time", completion=exact_step(sde, ode, spec.time.dt))


def note_exact_flow(state: Compilation) -> Compilation:
    """What the step is, its length and (raw coordinates) the moment ODE; with inputs or parameters inside A,
    the run-time exponential of the moment ODE (the updates then keep A(u, p) m). A moment ODE that reads
    parameters is not exported as `rhs` (whose functions take no parameters): `basis` shows the exponential's."""
    spec, system = state.spec, state.system
    parametric = bool(state.lifted.parameter_atoms)
    system = replace(system, notes=time_notes(spec, "exact", runtime=state.step == "run time",
                                              central=state.step == "central", parametric=parametric),
                     time_step=float(spec.time.dt))
    if state.step == "central":
        return replace(state, system=system)
    rhs = None if parametric else tuple(float_terms(terms) for terms in state.ode.rhs)
    exponential = None
    if state.step == "run time":
        try:
            # over the IR's atoms (prepared atoms for the parameters), as build_ir made the updates
            exponential = replace(runtime_exponential(system.updates if parametric else rhs, system.input_atoms,
                                                      len(system.inputs)),
                                  origin=spec.time.discretise_location or spec.time.location)
        except UnboundedMatrix as exc:
            raise SpecError(spec.time.location, f"discretise: exact with the run-time coefficient {exc.text} "
                            "multiplying moments in the moment ODE: the run-time exponential chooses its substeps "
                            "from a bound of ||A(u)|| in |u|, which this coefficient has not",
                            "use discretise: euler-maruyama, or keep such coefficients in terms without "
                            "moments (the forcing b(u))") from None
        system = replace(system, updates=exponential.linear)
        if exponential.stage == "prepare":   # A of parameters alone: the notes say the flow is prepared once
            system = replace(system, notes=time_notes(spec, "exact", runtime=True, parametric=True, prepared=True))
    return replace(state, system=replace(system, rhs=rhs, exponential=exponential))


EXACT_SDE_PASSES = (lift_continuous, plan_closure, find_dependence, add_constraint_moments, check_request_size,
                    derive_moment_ode, close_central_requests, take_exact_step, compute_law_moments, assemble_ir,
                    note_exact_flow, label_closure)


# --- continuous time, an approximate closure: the closed moment ODE, integrated by RK4 -------------------
# plan_closure (on EXACT_SDE_PASSES) finds that the SDE's moment ODE does not close and the spec asks for an
# approximate closure: the rest of the compile follows INTEGRATED_SDE_PASSES (algebra/closure_sde.py).

def close_moment_ode(state: Compilation) -> Compilation:
    closure = state.spec.closure
    algebra = CentralAlgebra(state.dependence, "unreduced")
    rule = ClosureRule(closure.method, closure.order, (r.exponents for r in state.lifted.requests),
                       algebra.central_factors, (), state.lifted.names)
    return replace(state, completion=closed_moment_ode(state.sde, rule, algebra))


def note_integrated_flow(state: Compilation) -> Compilation:
    """The step integrates the closed moment ODE (`updates` hold dm/dt): the IR's Integrator says how."""
    spec = state.spec
    integrator = Integrator("rk4", spec.closure.substeps or DEFAULT_SUBSTEPS, float(spec.time.dt))
    return replace(state, system=replace(state.system, integrator=integrator, time_step=float(spec.time.dt),
                                         notes=integrated_notes(spec, integrator)))


INTEGRATED_SDE_PASSES = (find_dependence, add_constraint_moments, check_request_size, close_moment_ode,
                         compute_law_moments, assemble_ir, note_integrated_flow, label_closure)


# What a progress display shows while each pass runs (a pass not named is part of the one before).
PHASES = {lift_discrete: "lifting the model", lift_continuous: "lifting the SDE", find_dependence: "finding the "
          "dependence", add_constraint_moments: "expanding the constraints", compute_law_moments: "computing the "
          "laws' moments", run_treering: "completing the basis (TreeRing)", derive_moment_ode: "deriving the moment "
          "ODE", close_moment_ode: "deriving the closed moment ODE", take_exact_step: "taking the exact step (matrix exponential)", assemble_ir: "assembling the IR "
          "(initial-moment tables)"}


def build_system(spec: Spec, options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> MomentSystem:
    """Spec to moment-system IR: the passes of its time model, in order, within the --max-seconds budget."""
    with budget.running(options.budget.max_seconds, progress):
        budget.locate(spec.location)
        try:
            state = _run_passes(Compilation.start(spec, options, progress))
        except CentralUnavailable as unavailable:    # central by default, where available: here it is not
            if _central_said(spec, options):
                raise
            state = _run_passes(replace(Compilation.start(spec, replace(options, central=False), progress),
                                        compile_notes=(unavailable.as_note(),)))
        check_finite(spec, state.system)     # no backend can print an overflow: each is the spec's error
        return state.system


def _central_said(spec: Spec, options: Options) -> Optional[bool]:
    """The coordinates the options, else the spec, ask for; None: not said (central, where available)."""
    return spec.central if options.central is None else options.central


def _run_passes(state: Compilation) -> Compilation:
    passes = list(EXACT_SDE_PASSES if state.exact else DISCRETE_PASSES)
    while passes:
        compile_pass = passes.pop(0)
        if compile_pass in PHASES:
            budget.phase(PHASES[compile_pass])
        state = compile_pass(state)
        if compile_pass is plan_closure and state.step == "integrated":
            passes = list(INTEGRATED_SDE_PASSES)
    return state


def compile_loaded(spec: Spec, language: str, options: Options = Options(),
                   progress: Optional[Callable[[int, int], None]] = None
                   ) -> Tuple[MomentSystem, Tuple[GeneratedFile, ...]]:
    """A read spec's IR and its generated files; the budget covers the rendering too."""
    with budget.running(options.budget.max_seconds, progress):
        system = build_system(spec, options, progress)
        budget.phase("rendering the code")
        return system, render(system, language, options=options)


def compile_spec(path: str, language: str = "python", options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> Tuple[GeneratedFile, ...]:
    """Read the spec at `path` and return the generated files of `language` (nothing is written)."""
    spec = load_spec(path, options.limits)
    return compile_loaded(spec, language, options, progress)[1]
