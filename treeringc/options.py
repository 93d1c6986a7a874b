"""What a compile is asked to do, apart from the spec: the options, their defaults and the targets.

This module imports nothing heavy (no SymPy, numpy or Jinja), so that the command line can decide that the
outputs are already current (treeringc.uptodate) without loading the compiler.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

LANGUAGES = ("python", "c", "cpp", "jax", "casadi")
# (template, output file name) of each target; the backends read their TEMPLATES from here
TARGETS = {
    "python": (("module.py.jinja", "{name}.py"),),
    "c": (("header.h.jinja", "{name}.h"), ("source.c.jinja", "{name}.c")),
    "cpp": (("header.hpp.jinja", "{name}.hpp"),),
    "jax": (("module.py.jinja", "{name}_jax.py"),),   # not NAME.py: --lang python and --lang jax share -o
    "casadi": (("module.py.jinja", "{name}_casadi.py"),),
}
# Targets that name themselves in the stamp, so that an up-to-date check never takes one target's file for
# another's (an output named by -o may hold either Python module).
STAMP_TAGS = {"jax": "jax", "casadi": "casadi"}
FORMS = ("reduced", "unreduced")
# How C and C++ steps are emitted: straight-line code, coefficient tables driven by a loop, or chosen by size
STEP_STYLES = ("auto", "straight", "table")
# Where a numpy or JAX module's table arrays go (shared/python_table.py): a file beside the module past
# TABLES_FILE_ABOVE bytes of them, always such a file (so that the outputs never depend on the spec's size:
# what a build system that declares them needs), or always inline
TABLES_FILE_MODES = ("auto", "always", "never")
# the targets that can write a tables file beside their module (backends/tables_file.py)
TABLES_FILE_TARGETS = ("python", "jax")
# Options that cannot change a target's files (`for_target`): the stamp leaves them out, so that switching one
# does not make that target's outputs out of date (C, C++ and CasADi write no tables file; CasADi always
# prints straight-line code, its graph being the table)
IGNORED_OPTIONS = {"c": ("tables_file",), "cpp": ("tables_file",), "casadi": ("tables_file", "step_style")}


@dataclass(frozen=True)
class Limits:
    """What the spec reader accepts, so that a hostile spec cannot hang the compiler; each is a flag of its
    own (`limit_flag`), which its error message names."""

    max_exponent: int = 64
    max_length: int = 10_000
    max_depth: int = 64
    max_nodes: int = 10_000
    max_terms: int = 100_000        # monomials the fully expanded expression may have (an upper bound)
    max_digits: int = 400           # significant digits of one numeric literal
    max_constant_bits: int = 1 << 16  # size of an exact constant such as 3^64^3
    max_requested_moments: int = 10_000  # moments a spec may list (order groups expand combinatorially)
    max_spec_bytes: int = 1 << 20   # bytes of a spec file


# what each limit bounds: the command line's help and docs/errors.md read these
LIMIT_HELP = {
    "max_exponent": "Largest exponent allowed in spec expressions (nested powers multiply).",
    "max_length": "Most characters in one spec expression.",
    "max_depth": "Deepest nesting of parentheses, signs and powers in one expression.",
    "max_nodes": "Most operators and operands in one expression.",
    "max_terms": "Most monomials one expression may expand to (an upper bound).",
    "max_digits": "Most significant digits of one numeric literal.",
    "max_constant_bits": "Most bits of an exact constant such as 3^64.",
    "max_requested_moments": "Most moments a spec may list under `moments` (order groups included).",
    "max_spec_bytes": "Largest spec file, in bytes.",
}


def limit_flag(name: str) -> str:
    """The command-line flag of a Limits field (max_nodes -> --max-nodes)."""
    return "--" + name.replace("_", "-")


def raise_hint(name: str) -> str:
    """The note of an error that a limit stopped: the flag that raises it."""
    return f"raise it with {limit_flag(name)}"


DEFAULT_LIMITS = Limits()


@dataclass(frozen=True)
class Budget:
    """When TreeRing gives up. Measured (docs/scale.md): the car at order 10 closes with 4574 moments of
    degree <= 19 in about 10 s; x' = x^2 + w doubles the degree each expansion and passes 64 within ~1 s."""

    max_moments: int = 5000
    max_seconds: float = 60.0        # the whole compile, every phase (treeringc/budget.py)
    max_degree: int = 64


@dataclass(frozen=True)
class Options:
    form: Optional[str] = None            # overrides the spec's form
    central: Optional[bool] = None        # overrides the spec's `central` (moment coordinates)
    limits: Limits = DEFAULT_LIMITS
    budget: Budget = Budget()
    precision: str = "double"             # C/C++ scalar type of generated literals ("double" or "float")
    templates: Optional[Path] = None
    step_style: str = "auto"              # straight-line or table step, every target (STEP_STYLES)
    # where the numpy and JAX modules' table arrays go (TABLES_FILE_MODES); "never" prints them inline
    # whatever their size, e.g. for a module executed from its text (tools/verify.py). The earlier booleans
    # still work: True is "auto", False "never".
    tables_file: str = "auto"

    def __post_init__(self):
        mode = self.tables_file
        if isinstance(mode, bool):
            mode = "auto" if mode else "never"
        if mode not in TABLES_FILE_MODES:
            raise ValueError(f"Options.tables_file is {self.tables_file!r}; expected one of "
                             f"{', '.join(TABLES_FILE_MODES)} (or True, False)")
        object.__setattr__(self, "tables_file", mode)


def for_target(options: Options, language: str) -> Options:
    """`options` with the fields that cannot change `language`'s files at their defaults (IGNORED_OPTIONS):
    what both the render and the up-to-date check stamp."""
    ignored = IGNORED_OPTIONS.get(language, ())
    return replace(options, **{name: getattr(Options, name) for name in ignored}) if ignored else options
