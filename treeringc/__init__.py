"""treeringc: compile stochastic (trigonometric) polynomial systems into exact moment propagators.

The Python API mirrors the pipeline: `load_spec` -> `build_system` (lift, dependence, moment values,
TreeRing, IR) -> `render` -> `writer.write`; `compile_spec` runs it all and returns the generated files.
"""
from ._version import __version__

# Every name loads on first use (PEP 562): the console script (treeringc._entry) must be able to catch a
# Ctrl-C that arrives while modules are still importing, which it cannot once an import runs at package
# level; and `treeringc.cli` and `treeringc.uptodate` start without SymPy.
_EXPORTS = {
    "NoClosureError": "errors", "SpecError": "errors", "TreeringcError": "errors", "Options": "options",
    "GeneratedFile": "backends.stamps", "render": "backends.render", "MomentSystem": "ir.types",
    "build_system": "pipeline", "compile_spec": "pipeline", "Spec": "frontend.spec", "load_spec": "frontend.spec", "load_spec_text": "frontend.spec",
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
