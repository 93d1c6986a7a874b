"""The stochastic car the planner steers: a moment propagator that treeringc generates from car.yaml.

`load_car` compiles the spec with the treeringc Python API and imports the generated module; nothing in the
planner propagates uncertainty by hand. The generated file is written to `generated/car.py` next to this
file (git-ignored; rewritten only when its content changes) so it can be read, and it is always current with
the installed treeringc. To look at it without running the planner:
    python -m treeringc.cli compile examples/dr_rrt/car.yaml -o examples/dr_rrt/generated/
"""
from __future__ import annotations

import importlib.util
import itertools
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Optional, Union

import treeringc
from treeringc.build.writer import plan as plan_files, write as write_files

HERE = Path(__file__).resolve().parent
SPEC = HERE / "car.yaml"
_imports = itertools.count()


@dataclass(frozen=True)
class Car:
    moments: ModuleType     # the generated module: propagate, initial_moments, mean, covariance, halfspace_risk
    dt: float               # seconds per step
    speed: float            # nominal speed (the spec's initial v)
    max_turn: float         # largest heading change per step, rad

    @property
    def step_length(self) -> float:
        """Metres driven per step at the nominal speed."""
        return self.dt * self.speed

    @property
    def turning_radius(self) -> float:
        """The Dubins radius: turning by max_turn every step of step_length traces this circle."""
        return self.step_length / self.max_turn


def load_car(spec_path: Union[str, Path] = SPEC, generated_dir: Optional[Union[str, Path]] = None,
             max_seconds: Optional[float] = None) -> Car:
    """Compile `spec_path` to Python with treeringc (within `max_seconds`, default the compiler's budget),
    import it and read the planner's constants."""
    from treeringc.options import Budget, Options

    spec = treeringc.load_spec(str(spec_path))
    constants = {name: float(value) for name, value in spec.constants}
    options = Options(budget=Budget(max_seconds=max_seconds)) if max_seconds is not None else Options()
    (generated,) = treeringc.render(treeringc.build_system(spec, options), "python")
    directory = Path(generated_dir) if generated_dir is not None else HERE / "generated"
    directory.mkdir(parents=True, exist_ok=True)
    write_files(plan_files([generated], str(directory)))
    path = directory / generated.name
    module_spec = importlib.util.spec_from_file_location(f"dr_rrt_{spec.name}_{next(_imports)}", path)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return Car(module, constants["dt"], constants["speed"], constants["max_turn"])
