"""treeringc: compile stochastic (trigonometric) polynomial systems into exact moment propagators.

The Python API mirrors the pipeline: `load_spec` -> `build_system` (lift, dependence, moment values,
TreeRing, IR) -> `render` -> `writer.write`; `compile_spec` runs it all and returns the generated files.
"""
from ._version import __version__
from .errors import NoClosureError, SpecError, TreeringcError
from .options import Options
from .render import GeneratedFile, render

# The compiler's stages import SymPy: they load on first use (PEP 562), so that `treeringc.cli` and
# `treeringc.uptodate` start without it.
_LAZY = {"MomentSystem": "ir", "build_system": "pipeline", "compile_spec": "pipeline", "Spec": "spec",
         "load_spec": "spec", "load_spec_text": "spec"}

__all__ = ["__version__", "NoClosureError", "SpecError", "TreeringcError", "Options", "GeneratedFile", "render",
           *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
