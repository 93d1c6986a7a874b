"""treeringc: compile stochastic (trigonometric) polynomial systems into exact moment propagators.

The Python API mirrors the pipeline: `load_spec` -> `build_system` (lift, dependence, moment values,
TreeRing, IR) -> `render` -> `writer.write`; `compile_spec` runs it all and returns the generated files.
"""
import sys
import types

from ._version import __version__

# Every name loads on first use (PEP 562): the console script (treeringc._entry) must be able to catch a
# Ctrl-C that arrives while modules are still importing, which it cannot once an import runs at package
# level; and `treeringc.cli` and `treeringc.uptodate` start without SymPy.
_EXPORTS = {
    "NoClosureError": "errors", "SpecError": "errors", "TreeringcError": "errors", "Options": "options",
    "GeneratedFile": "render", "render": "render", "MomentSystem": "ir", "build_system": "pipeline",
    "compile_spec": "pipeline", "Spec": "spec", "load_spec": "spec", "load_spec_text": "spec",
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


class _Package(types.ModuleType):
    """Importing a submodule binds it as an attribute of its package; `treeringc.render` is the function
    `render` (as when this file imported it eagerly), not the module of the same name."""

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
