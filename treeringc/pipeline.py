"""The compiler as a chain of pure stages: spec -> lifted system -> dependence -> moment values ->
TreeRing completion -> IR -> rendered files. Each stage lives in its own module."""
from __future__ import annotations

from typing import Callable, Optional, Tuple

from .constraints import lift_constraints, with_constraint_moments
from .dependence import infer_dependence
from .ir import MomentSystem, build_ir
from .lift import lift
from .moment_values import disturbance_moments
from .options import Options
from .render import GeneratedFile, render
from .spec import Spec, load_spec
from .treering import complete

__all__ = ["Options", "build_system", "compile_spec"]


def build_system(spec: Spec, options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> MomentSystem:
    """Spec to moment-system IR."""
    form = options.form or spec.form
    lifted = lift(spec)
    dependence = infer_dependence(lifted)
    lifted, constraints = with_constraint_moments(lifted, dependence, form, lift_constraints(lifted))
    values = disturbance_moments(lifted)
    completion = complete(lifted, dependence, values, form, options.budget, progress)
    return build_ir(lifted, completion, values, constraints, dependence)


def compile_spec(path: str, language: str = "python", options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> Tuple[GeneratedFile, ...]:
    """Read the spec at `path` and return the generated files of `language` (nothing is written)."""
    spec = load_spec(path, options.limits)
    system = build_system(spec, options, progress)
    return render(system, language, options=options)
