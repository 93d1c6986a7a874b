"""The compiler as a chain of pure stages: spec -> lifted system -> dependence -> moment values ->
TreeRing completion -> IR -> rendered files. Each stage lives in its own module."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Optional, Tuple

from .dependence import infer_dependence
from .expr import DEFAULT_LIMITS, Limits
from .generator import exact_step, moment_ode
from .ir import MomentSystem, _float_terms, build_ir, time_notes
from .lift import lift, lift_sde
from .moment_values import disturbance_moments
from .render import GeneratedFile, render
from .spec import Spec, load_spec
from .treering import Budget, complete


@dataclass(frozen=True)
class Options:
    form: Optional[str] = None            # overrides the spec's form
    limits: Limits = DEFAULT_LIMITS
    budget: Budget = Budget()
    precision: str = "double"             # C/C++ scalar type of generated literals ("double" or "float")
    templates: Optional[Path] = None


def build_system(spec: Spec, options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> MomentSystem:
    """Spec to moment-system IR."""
    if spec.time is not None and spec.time.discretise == "exact":
        return _exact_system(spec, options, progress)
    # A discrete spec, or the Euler-Maruyama step the spec reader wrote for a continuous one.
    lifted = lift(spec)
    dependence = infer_dependence(lifted)
    values = disturbance_moments(lifted)
    completion = complete(lifted, dependence, values, options.form or spec.form, options.budget, progress)
    system = build_ir(lifted, completion, values)
    if spec.time is not None:
        system = replace(system, notes=time_notes(spec, spec.time.discretise), time_step=float(spec.time.dt))
    return system


def _exact_system(spec: Spec, options: Options, progress) -> MomentSystem:
    """Continuous time, discretised exactly: lift the SDE, complete the moment ODE under the generator, take
    its flow over dt. The basis is unreduced: a product of moments would make the moment ODE nonlinear."""
    sde = lift_sde(spec)
    ode = moment_ode(sde, options.budget, progress)
    completion = exact_step(sde, ode, spec.time.dt)
    system = build_ir(sde.lifted, completion, disturbance_moments(sde.lifted))
    return replace(system, notes=time_notes(spec, "exact"), time_step=float(spec.time.dt),
                   rhs=tuple(_float_terms(terms) for terms in ode.rhs))


def compile_spec(path: str, language: str = "python", options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> Tuple[GeneratedFile, ...]:
    """Read the spec at `path` and return the generated files of `language` (nothing is written)."""
    spec = load_spec(path, options.limits)
    system = build_system(spec, options, progress)
    return render(system, language, options.templates, options.precision)
