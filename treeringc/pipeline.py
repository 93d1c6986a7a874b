"""The compiler as a chain of pure stages: spec -> lifted system -> dependence -> moment values ->
TreeRing completion -> IR -> rendered files. Each stage lives in its own module."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Tuple

from .dependence import infer_dependence
from .expr import DEFAULT_LIMITS, Limits
from .ir import MomentSystem, build_ir
from .lift import lift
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
    started = time.monotonic()     # --max-seconds covers lifting as well as TreeRing
    lifted = lift(spec, started + options.budget.max_seconds)
    dependence = infer_dependence(lifted)
    values = disturbance_moments(lifted)
    completion = complete(lifted, dependence, values, options.form or spec.form, options.budget, progress, started)
    return build_ir(lifted, completion, values)


def compile_spec(path: str, language: str = "python", options: Options = Options(),
                 progress: Optional[Callable[[int, int], None]] = None) -> Tuple[GeneratedFile, ...]:
    """Read the spec at `path` and return the generated files of `language` (nothing is written)."""
    spec = load_spec(path, options.limits)
    system = build_system(spec, options, progress)
    return render(system, language, options.templates, options.precision)
