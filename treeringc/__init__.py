"""treeringc: compile stochastic (trigonometric) polynomial systems into exact moment propagators.

The Python API mirrors the pipeline: `load_spec` -> `build_system` (lift, dependence, moment values,
TreeRing, IR) -> `render` -> `writer.write`; `compile_spec` runs it all and returns the generated files.
"""
from ._version import __version__
from .errors import NoClosureError, SpecError, TreeringcError
from .ir import MomentSystem
from .pipeline import Options, build_system, compile_spec
from .render import GeneratedFile, render
from .spec import Spec, load_spec, load_spec_text

__all__ = [
    "__version__", "NoClosureError", "SpecError", "TreeringcError", "MomentSystem", "Options", "build_system",
    "compile_spec", "GeneratedFile", "render", "Spec", "load_spec", "load_spec_text",
]
