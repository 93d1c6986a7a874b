"""The command-line inputs of `treeringc verify`: the run-time inputs file, --point, --param and --constraint.

Takes a `Spec` and the options' texts; gives the `Scenario` (treeringc.tools.simulate) to verify and the chosen
constraints with their arguments. A bad value of an option is an `OptionError` (the CLI reports it as a usage
error of that option); a bad inputs file, or a spec with inputs but no file, is a SpecError at its position.
"""
from __future__ import annotations

import csv
import math
from typing import Dict, Optional, Tuple

import numpy as np

from ..errors import Location, SpecError, did_you_mean
from ..frontend.spec import Spec
from .simulate import Scenario, check_point

DEFAULT_STEPS = 50


def read_inputs(path: str, spec: Spec, steps: Optional[int]) -> np.ndarray:
    """Input rows from a CSV file: a header naming every input of the spec, then one row per step."""
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise SpecError(Location(path), f"cannot read inputs: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise SpecError(Location(path), "inputs file is not UTF-8 text") from None
    if not rows:
        raise SpecError(Location(path), "inputs file is empty", "the first row names the inputs: "
                        + ",".join(spec.inputs))
    def column(row, i):   # 1-based character column of cell i (exact for unquoted cells)
        return 1 + sum(len(cell) + 1 for cell in row[:i])

    header = [cell.strip() for cell in rows[0]]
    for col, name in enumerate(header):
        if name not in spec.inputs:
            raise SpecError(Location(path, 1, column(rows[0], col)), f"column '{name}' is not an input of the spec",
                            did_you_mean(name, spec.inputs) or "inputs: " + ", ".join(spec.inputs) or "none")
        if header.index(name) != col:
            raise SpecError(Location(path, 1, column(rows[0], col)), f"input '{name}' has two columns")
    missing = [name for name in spec.inputs if name not in header]
    if missing:
        raise SpecError(Location(path, 1, 1), f"inputs file has no column for input '{missing[0]}'")
    body = [(line, row) for line, row in enumerate(rows[1:], start=2) if any(cell.strip() for cell in row)]
    values = np.empty((len(body), len(spec.inputs)))
    for r, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise SpecError(Location(path, line, 1), f"row has {len(row)} values but the header {len(header)}")
        for col, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise SpecError(Location(path, line, column(row, col)), f"'{cell.strip()}' is not a number") from None
            if not math.isfinite(value):
                raise SpecError(Location(path, line, column(row, col)), f"input value '{cell.strip()}' is not finite")
            values[r, spec.inputs.index(header[col])] = value
    if steps is not None:
        if steps > len(body):
            raise SpecError(Location(path), f"inputs file has {len(body)} rows but --steps is {steps}",
                            "give one row per step")
        values = values[:steps]
    return values


class OptionError(ValueError):
    """A bad command-line value (not a spec error): the CLI reports it as a usage error of `option`."""

    def __init__(self, option: str, message: str):
        self.option = option
        super().__init__(message)


def parse_points(items, spec: Spec, option: str = "--point") -> Tuple[Tuple[str, float], ...]:
    """--point name=value pairs (or --param ones), in the spec's state (parameter) order."""
    names = spec.state_names if option == "--point" else spec.parameter_names
    kind = "state" if option == "--point" else "parameter"
    point = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise OptionError(option, f"'{item}' is not of the form NAME=VALUE")
        if name not in names:
            hint = did_you_mean(name, names) or f"{kind}s: " + (", ".join(names) or "none")
            raise OptionError(option, f"'{name}' is not a {kind} of {spec.name} ({hint})")
        try:
            value = float(text)
        except ValueError:
            raise OptionError(option, f"'{text.strip()}' (for {name}) is not a number") from None
        if not math.isfinite(value):
            raise OptionError(option, f"the value of {name} is not finite")
        point[name] = value
    return tuple((name, point[name]) for name in names if name in point)


def parse_constraints(items, spec: Spec) -> Tuple[Tuple[str, Tuple[Tuple[str, float], ...]], ...]:
    """--constraint NAME or NAME:ARG=VALUE,... items, plus every constraint without args (always checked)."""
    declared = {c.name: c for c in spec.constraints}
    chosen: Dict[str, Tuple[Tuple[str, float], ...]] = {}
    for item in items:
        name, _, rest = item.partition(":")
        name = name.strip()
        if name not in declared:
            hint = did_you_mean(name, declared) or "constraints: " + (", ".join(declared) or "none")
            raise OptionError("--constraint", f"'{name}' is not a constraint of {spec.name} ({hint})")
        values = {}
        for pair in filter(None, (p.strip() for p in rest.split(","))):
            arg, sep, text = pair.partition("=")
            arg = arg.strip()
            if not sep or arg not in declared[name].args:
                raise OptionError("--constraint", f"'{pair}' in '{item}' is not ARG=VALUE for an argument of "
                                                  f"{name} ({', '.join(declared[name].args) or 'none'})")
            try:
                values[arg] = float(text)
            except ValueError:
                raise OptionError("--constraint", f"'{text.strip()}' (for {arg}) is not a number") from None
            if not math.isfinite(values[arg]):
                raise OptionError("--constraint", f"the value of {arg} is not finite")
        missing = [a for a in declared[name].args if a not in values]
        if missing:
            raise OptionError("--constraint", f"'{item}' gives no value for {', '.join(missing)}",)
        chosen[name] = tuple((a, values[a]) for a in declared[name].args)
    for c in spec.constraints:
        if not c.args:
            chosen.setdefault(c.name, ())
    return tuple((c.name, chosen[c.name]) for c in spec.constraints if c.name in chosen)


def scenario_of(spec: Spec, steps: Optional[int], inputs_path: Optional[str], points=(), params=()) -> Scenario:
    point = parse_points(points, spec)
    given = dict(parse_points(params, spec, "--param"))
    parameters = tuple((p.name, given.get(p.name, float(p.default))) for p in spec.parameters)
    check_point(spec, dict(point))
    inputs = None
    if spec.inputs:
        if inputs_path is None:
            raise SpecError(spec.inputs_location or spec.location, "the spec has inputs (" + ", ".join(spec.inputs) + ")",
                            "pass --inputs FILE.csv: a header row of input names, then one row per step")
        inputs = read_inputs(inputs_path, spec, steps)
        steps = inputs.shape[0] if steps is None else steps
    elif inputs_path is not None:
        raise OptionError("--inputs", f"{spec.name} has no inputs, so there is nothing to feed")
    return Scenario(DEFAULT_STEPS if steps is None else steps, inputs, point, parameters)
