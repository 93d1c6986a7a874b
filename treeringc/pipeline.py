"""The compiler as a chain of pure stages: spec -> lifted system -> dependence -> moment values ->
TreeRing completion -> IR -> rendered files. Each stage lives in its own module."""
from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable, Optional, Tuple

from .algebra.central import central_shape
from .algebra.central_exact import central_exact_step, closed_requests
from .algebra.constraints import lift_constraints, with_constraint_moments
from .algebra.dependence import infer_dependence
from .errors import NoClosureError, SpecError
from .algebra.generator import exact_step, inputs_in_matrix, moment_ode
from .ir.system import MomentSystem, _float_terms, build_ir, runtime_exponential, time_notes
from .algebra.lift import lift, lift_sde
from .laws.moment_values import disturbance_moments
from .options import Options
from .backends.render import GeneratedFile, render
from .frontend.spec import Spec, load_spec
from .algebra.treering import Completion, complete

__all__ = ["Options", "build_system", "compile_spec"]


def build_system(spec: Spec, options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> MomentSystem:
    """Spec to moment-system IR."""
    central = spec.central if options.central is None else options.central
    if spec.time is not None and spec.time.discretise == "exact":
        return _exact_system(spec, options, progress, central)
    # A discrete spec, or the Euler-Maruyama step the spec reader wrote for a continuous one.
    form = options.form or spec.form
    started = time.monotonic()     # --max-seconds covers lifting as well as TreeRing
    lifted = lift(spec, started + options.budget.max_seconds)
    dependence = infer_dependence(lifted)
    lifted, constraints = with_constraint_moments(lifted, dependence, form, lift_constraints(lifted), central)
    values = disturbance_moments(lifted)
    _check_request_size(lifted, options)
    shape = central_shape(lifted, dependence, values, form) if central else None
    completion = complete(lifted, dependence, values, form, options.budget, progress, shape, started)
    system = build_ir(lifted, completion, values, constraints, dependence)
    if spec.time is not None:
        system = replace(system, notes=time_notes(spec, spec.time.discretise), time_step=float(spec.time.dt))
    return system


def _exact_system(spec: Spec, options: Options, progress, central: bool = False) -> MomentSystem:
    """Continuous time, discretised exactly: lift the SDE, complete the moment ODE under the generator, take
    its flow over dt. The basis is unreduced: a product of moments would make the moment ODE nonlinear. In
    central coordinates the flow is composed with the conversions (treeringc/central_exact.py)."""
    sde = lift_sde(spec)
    dependence = infer_dependence(sde.lifted)     # only read by the constraints; the basis is unreduced
    lifted, constraints = with_constraint_moments(sde.lifted, dependence, "unreduced", lift_constraints(sde.lifted),
                                                  central)
    sde = replace(sde, lifted=lifted)
    _check_request_size(sde.lifted, options)
    ode = moment_ode(sde, options.budget, progress)
    if central:
        closed = closed_requests(sde, ode.basis)
        if closed is not None:     # the conversions need every sub-monomial, with its own rows
            sde = closed
            ode = moment_ode(sde, options.budget, progress)
        if inputs_in_matrix(sde, ode):
            raise SpecError(spec.time.location, "central coordinates are not available with `discretise: exact` "
                            "when inputs multiply moments in the moment ODE", "the exponential is then taken at "
                            "run time, where the offsets would not cancel; use --raw (or central: false), or "
                            "discretise: euler-maruyama")
        raw = exact_step(sde, ode, spec.time.dt)
        completion = central_exact_step(raw, dependence, len(sde.lifted.input_atoms))
        system = build_ir(sde.lifted, completion, disturbance_moments(sde.lifted), constraints, dependence)
        return replace(system, notes=time_notes(spec, "exact", central=True), time_step=float(spec.time.dt))
    rhs = tuple(_float_terms(terms) for terms in ode.rhs)
    if inputs_in_matrix(sde, ode):     # the exponential depends on the inputs: taken at run time
        completion = Completion("unreduced", ode.basis, ode.parents,
                                tuple(tuple(t for t in terms if t.factors) for terms in ode.rhs), ())
        system = build_ir(sde.lifted, completion, disturbance_moments(sde.lifted), constraints, dependence)
        return replace(system, notes=time_notes(spec, "exact", runtime=True), time_step=float(spec.time.dt),
                       rhs=rhs, exponential=runtime_exponential(rhs, system.input_atoms, len(system.inputs)))
    completion = exact_step(sde, ode, spec.time.dt)
    system = build_ir(sde.lifted, completion, disturbance_moments(sde.lifted), constraints, dependence)
    return replace(system, notes=time_notes(spec, "exact"), time_step=float(spec.time.dt), rhs=rhs)


def _check_request_size(lifted, options: Options) -> None:
    """A spec that itself asks for more moments than --max-moments is told so, not "no finite closure"."""
    requested = {}
    for request in lifted.requests:
        requested.setdefault(request.exponents, request.location)
    limit = options.budget.max_moments
    if len(requested) > limit:
        first = next(iter(requested.values()))
        raise NoClosureError(first, f"the spec requests {len(requested)} moments, more than the limit of {limit}",
                             "raise the limit with --max-moments (the closure has at least as many moments)")


def compile_spec(path: str, language: str = "python", options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> Tuple[GeneratedFile, ...]:
    """Read the spec at `path` and return the generated files of `language` (nothing is written)."""
    spec = load_spec(path, options.limits)
    system = build_system(spec, options, progress)
    return render(system, language, options=options)
