"""`treeringc verify`: the compiled moment system against naive Monte Carlo and the linearised system.

Every moment of the basis is compared at every step t = 0..T with a z-score

    z = (exact - MC mean) / SE,   SE = sqrt(s^2 / N + floor^2),

where s is the sample standard deviation of the monomial over the N Monte Carlo paths and floor =
1e-9 * max(1, |exact|) allows for the coefficients having been rounded to doubles (it only matters for
moments the simulation makes deterministic, such as E[x] at t = 0 under a point law). Under a correct system
each z is approximately N(0, 1), so the largest of K comparisons grows like sqrt(2 ln K); the default
threshold is therefore max(5, z_K), z_K the Bonferroni bound for a family-wise false-alarm rate of 1e-3
(5.0 up to K ~ 1700, 5.3 at K = 10^4).

Cost: the sample variance s^2 of N independent draws has relative standard error sqrt((kappa - 1) / N)
(kappa = mu_4 / sigma^4 the kurtosis; Var[s^2] = sigma^4 (kappa - 1) / N + O(N^-2)), so a relative error r on a
variance needs N = (kappa - 1) / r^2 samples: 2 / r^2 = 20 000 for Gaussian data at r = 1%. The report takes
kappa from the simulation (the largest over the plotted variables and steps).
"""
from __future__ import annotations

import csv
import json
import math
import time
import types
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from ..algebra.constraints import lift_constraints, taylor
from ..ir.types import MomentSystem
from ..algebra.lift import lift
from .linearise import Linearised, lifted_mean_variance, linearise
from ..backends.render import render
from ..errors import Location, SpecError, did_you_mean
from .simulate import Scenario, check_point, sample_paths
from ..frontend.spec import Spec, substitute_parameters

EXIT_MISMATCH = 1            # the exit code of a failed verification
DEFAULT_STEPS = 50
DEFAULT_SAMPLES = 20_000
DEFAULT_THRESHOLD = 5.0
FAMILY_WISE_RATE = 1e-3
RELATIVE_ERROR_TARGET = 0.01
SE_FLOOR = 1e-9
TABLE_ROWS = 8
MIN_RAW_DIGITS = 6           # verify fails when the raw form keeps fewer significant digits of a variance
EXACT_REPEATS = 3


# --- command-line inputs ------------------------------------------------------------------------------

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
            raise SpecError(spec.location, "the spec has inputs (" + ", ".join(spec.inputs) + ")",
                            "pass --inputs FILE.csv: a header row of input names, then one row per step")
        inputs = read_inputs(inputs_path, spec, steps)
        steps = inputs.shape[0] if steps is None else steps
    elif inputs_path is not None:
        raise OptionError("--inputs", f"{spec.name} has no inputs, so there is nothing to feed")
    return Scenario(DEFAULT_STEPS if steps is None else steps, inputs, point, parameters)


# --- the exact side: the generated Python module, in process -----------------------------------------

def generated_source(system: MomentSystem) -> str:
    (generated,) = render(system, "python")
    return generated.content


def load_module(source: str, name: str) -> types.ModuleType:
    """Execute generated Python source as a fresh module (it is our own output, not spec text)."""
    module = types.ModuleType(f"treeringc_verify_{name}")
    exec(compile(source, f"<generated {name}.py>", "exec"), module.__dict__)  # noqa: S102 - our generated code
    return module


def load_module_file(path: str, system: MomentSystem) -> types.ModuleType:
    """A generated module from disk (`verify --module`), checked to have `system`'s states and basis."""
    try:
        with open(path, encoding="utf-8") as handle:
            source = handle.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(Location(path), f"cannot read module: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        module = load_module(source, system.name)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - any failure of a user-supplied file is a user error
        # SystemExit too: a module that calls sys.exit(0) must not end verify as a success
        raise SpecError(Location(path), f"cannot load module: {type(exc).__name__}: {exc}") from None
    for attribute, expected in (("STATES", system.states), ("MOMENTS", system.moments)):
        try:
            found = tuple(getattr(module, attribute, ()))
        except TypeError:
            found = None
        if found != tuple(expected):
            raise SpecError(Location(path), f"module's {attribute} differ from the spec's compiled system",
                            "regenerate it with `treeringc compile` (and the same --form)")
    module._treeringc_user_file = path
    missing = [name for name in ("step", "propagate", "initial_moments") if not callable(getattr(module, name, None))]
    if missing:
        raise SpecError(Location(path), f"module is not a generated treeringc module: it has no function "
                        f"{', '.join(missing)}", "regenerate it with `treeringc compile`")
    return module


# --- statistics ---------------------------------------------------------------------------------------

def normal_tail(z: float) -> float:
    """P(|Z| > z) for Z ~ N(0, 1)."""
    return math.erfc(z / math.sqrt(2.0))


def bonferroni_threshold(comparisons: int, rate: float = FAMILY_WISE_RATE) -> float:
    """The z with P(|Z| > z) = rate / comparisons (bisection; the tail is monotone)."""
    target = rate / max(comparisons, 1)
    low, high = 0.0, 40.0
    for _ in range(200):
        middle = (low + high) / 2
        if normal_tail(middle) > target:
            low = middle
        else:
            high = middle
    return high


def samples_needed(kurtosis: float, relative_error: float = RELATIVE_ERROR_TARGET) -> float:
    """N for a relative standard error `relative_error` on a sample variance: (kappa - 1) / r^2."""
    return (kurtosis - 1.0) / relative_error ** 2


# --- the report ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Variable:
    """One plotted/output variable: mean and variance over t from each method."""

    name: str
    exact_mean: np.ndarray
    exact_variance: np.ndarray
    mc_mean: np.ndarray
    mc_variance: np.ndarray
    mc_kurtosis: np.ndarray
    lin_mean: np.ndarray
    lin_variance: np.ndarray


@dataclass(frozen=True)
class Derived:
    """Variances and covariances of the output variables over t: exact against Monte Carlo.

    The Monte Carlo estimate is the sample mean of (x_a - m_a)(x_b - m_b), centred about the exact means
    m (so that it is unbiased when the exact means are right, which their own z-scores check), with the
    standard error of that sample mean."""

    names: Tuple[str, ...]      # "Var[x]", "Cov[x,y]"
    exact: np.ndarray           # (steps + 1, pairs)
    mc: np.ndarray
    se: np.ndarray
    z: np.ndarray


@dataclass(frozen=True)
class ConstraintCheck:
    """E[g], Var[g] and the Cantelli bound of one constraint at given args, against the simulated g."""

    name: str
    args: Tuple[Tuple[str, float], ...]
    exact_mean: np.ndarray
    exact_variance: np.ndarray
    mc_mean: np.ndarray
    mc_variance: np.ndarray
    z_mean: np.ndarray
    z_variance: np.ndarray
    bound: np.ndarray              # Cantelli upper bound on P(g > 0)
    frequency: np.ndarray          # Monte Carlo frequency of g > 0
    frequency_se: np.ndarray

    @property
    def worst_z(self) -> float:
        return float(max(np.max(np.abs(self.z_mean)), np.max(np.abs(self.z_variance))))

    def bound_holds(self, threshold: float) -> bool:
        return bool(np.all(self.bound >= self.frequency - threshold * self.frequency_se))


@dataclass(frozen=True)
class Report:
    spec_name: str
    moments: Tuple[str, ...]
    steps: int
    samples: int
    seed: int
    exact: np.ndarray           # (steps + 1, n_moments)
    mc_mean: np.ndarray
    mc_se: np.ndarray
    z: np.ndarray
    threshold: float
    threshold_rule: str
    variables: Tuple[Variable, ...]
    linearised: Linearised
    timing: Dict[str, float] = field(default_factory=dict)
    coordinates: str = "raw"
    derived: Optional[Derived] = None
    # Significant digits of the raw form's variances and covariances at each step, against the central
    # form of the same system (None when there is no covariance output or the central form did not close).
    raw_digits: Optional[np.ndarray] = None
    constraints: Tuple[ConstraintCheck, ...] = ()

    @property
    def comparisons(self) -> int:
        return int(self.z.size) + (int(self.derived.z.size) if self.derived is not None else 0)

    @property
    def worst_derived(self) -> Tuple[float, Optional[str], Optional[int]]:
        if self.derived is None or not self.derived.z.size:
            return 0.0, None, None
        t, j = divmod(int(np.argmax(np.abs(self.derived.z))), self.derived.z.shape[1])
        return float(abs(self.derived.z[t, j])), self.derived.names[j], t

    @property
    def digits_lost(self) -> bool:
        """The raw form kept fewer than MIN_RAW_DIGITS significant digits of a variance at some step."""
        return (self.coordinates == "raw" and self.raw_digits is not None and self.raw_digits.size > 0
                and float(np.min(self.raw_digits)) < MIN_RAW_DIGITS)

    @property
    def worst(self) -> Tuple[int, int]:
        """(t, moment index) of the largest |z| (the first one on ties)."""
        flat = int(np.argmax(np.abs(self.z)))
        return divmod(flat, self.z.shape[1])

    @property
    def worst_z(self) -> float:
        t, k = self.worst
        return float(abs(self.z[t, k]))

    @property
    def passed(self) -> bool:
        return (self.worst_z < self.threshold and self.worst_derived[0] < self.threshold and not self.digits_lost
                and all(c.worst_z < self.threshold and c.bound_holds(self.threshold) for c in self.constraints))

    def table(self, rows: int = TABLE_ROWS) -> List[Tuple[str, int, float, float, float, float]]:
        """The `rows` worst comparisons: (moment, t, exact, MC mean, SE, z)."""
        order = np.argsort(-np.abs(self.z), axis=None, kind="stable")[:rows]
        result = []
        for flat in order:
            t, k = divmod(int(flat), self.z.shape[1])
            result.append((self.moments[k], t, float(self.exact[t, k]), float(self.mc_mean[t, k]),
                           float(self.mc_se[t, k]), float(self.z[t, k])))
        return result

    def cost(self) -> Dict[str, float]:
        kurtosis = max((float(np.nanmax(v.mc_kurtosis[1:])) for v in self.variables
                        if v.mc_kurtosis.size > 1 and np.isfinite(v.mc_kurtosis[1:]).any()), default=3.0)
        needed = samples_needed(kurtosis)
        return {"relative_error_target": RELATIVE_ERROR_TARGET, "kurtosis_max": kurtosis,
                "samples_needed": needed,
                "achieved_relative_error": math.sqrt(max(kurtosis - 1.0, 0.0) / self.samples)}


def _plot_variables(system: MomentSystem, variables) -> List[int]:
    """Lifted variables to report: the spec's outputs, else the first two states with E[p] and E[p^2]."""
    index = {e: i for i, e in enumerate(system.exponents)}

    def unit(i, power):
        e = [0] * len(system.states)
        e[i] = power
        return tuple(e)

    def available(i):
        return unit(i, 1) in index and unit(i, 2) in index

    wanted = [system.states.index(n) for n in system.covariance_vars + system.mean_vars]
    chosen = [i for i in dict.fromkeys(wanted) if available(i)]
    if not chosen:
        chosen = [i for i in range(len(system.states)) if available(i)][:2]
    return chosen


def _monomial(lifted: np.ndarray, exponents) -> np.ndarray:
    value = np.ones(lifted.shape[1])
    for i, e in enumerate(exponents):
        if e:
            value = value * lifted[i] ** e
    return value


def run(spec: Spec, system: MomentSystem, scenario: Scenario, samples: int, seed: int,
        threshold: Optional[float] = None, module: Optional[types.ModuleType] = None,
        progress: Optional[Callable[[int], None]] = None, constraints=()) -> Report:
    """Compare `system` (or `module`, its generated Python, possibly altered by a test) with Monte Carlo.

    `module` is the seam for checking that verify catches a wrong system: pass a module built by
    `load_module` from a transformed `generated_source(system)`.
    """
    timing = {}
    started = time.perf_counter()
    if module is None:
        module = load_module(generated_source(system), system.name)
    timing["load_seconds"] = time.perf_counter() - started

    inputs = scenario.inputs if system.inputs else None
    params = {"params": dict(scenario.parameters)} if system.parameters else {}
    best = math.inf
    for _ in range(EXACT_REPEATS):   # the best of a few runs: the exact side is cheap, timing noise is not
        started = time.perf_counter()
        try:
            exact = np.asarray(module.propagate(module.initial_moments(**dict(scenario.point), **params),
                                                scenario.steps, inputs, **params), dtype=np.float64)
            if exact.shape != (scenario.steps + 1, system.n_moments):
                raise ValueError(f"propagate returned shape {exact.shape}, not "
                                 f"{(scenario.steps + 1, system.n_moments)}")
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a --module file that misbehaves is a user error
            where = getattr(module, "_treeringc_user_file", None)   # set by load_module_file for --module
            if where is not None:
                raise SpecError(Location(str(where)), f"the module failed: {type(exc).__name__}: {exc}") from None
            if not params or not isinstance(exc, ValueError):
                raise
            raise OptionError("--param", str(exc)) from None
        best = min(best, time.perf_counter() - started)
    # the simulation and the linearisation see the spec with the parameter values as numbers
    spec = substitute_parameters(spec, dict(scenario.parameters))
    timing["exact_seconds"] = best

    lifted_system = lift(spec)
    variables = lifted_system.variables
    polynomials = {c.name: c for c in lift_constraints(lifted_system)}
    g_stats = np.empty((scenario.steps + 1, len(constraints), 5))   # mean, variance, SE of both, P(g > 0)
    chosen = _plot_variables(system, variables)
    covariance = [system.states.index(n) for n in system.covariance_vars]
    pairs = [(covariance[a], covariance[b]) for a in range(len(covariance)) for b in range(a, len(covariance))]
    derived_mc = np.empty((scenario.steps + 1, len(pairs)))
    derived_sd = np.empty_like(derived_mc)
    n_moments = system.n_moments
    mc_mean = np.empty((scenario.steps + 1, n_moments))
    mc_sd = np.empty_like(mc_mean)
    var_stats = np.empty((scenario.steps + 1, len(chosen), 3))   # mean, variance, kurtosis
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    for t, state in sample_paths(spec, scenario, samples, rng, progress):
        lifted = np.empty((len(variables), samples))
        for i, var in enumerate(variables):
            value = state[var.state]
            lifted[i] = value if var.kind == "poly" else (np.cos(value) if var.kind == "cos" else np.sin(value))
        centre = _exact_means(system, exact[t]) if system.central else None
        for k, exponents in enumerate(system.exponents):
            value = _monomial(lifted if centre is None or sum(exponents) == 1 else lifted - centre, exponents)
            mc_mean[t, k] = value.mean()
            mc_sd[t, k] = value.std(ddof=1) if samples > 1 else 0.0
        for j, (a, b) in enumerate(pairs):
            means = _exact_means(system, exact[t])
            value = (lifted[a] - means[a]) * (lifted[b] - means[b])
            derived_mc[t, j] = value.mean()
            derived_sd[t, j] = value.std(ddof=1) if samples > 1 else 0.0
        for c, (name, args) in enumerate(constraints):
            g = _constraint_samples(polynomials[name], dict(args), lifted, centre)
            centred = g - g.mean()
            second, fourth = float(np.mean(centred ** 2)), float(np.mean(centred ** 4))
            g_stats[t, c] = (g.mean(), g.var(ddof=1) if samples > 1 else 0.0, math.sqrt(second / samples),
                             math.sqrt(max(fourth - second ** 2, 0.0) / samples), float(np.mean(g > 0)))
        for j, i in enumerate(chosen):
            centred = lifted[i] - lifted[i].mean()
            m2 = float(np.mean(centred ** 2))
            m4 = float(np.mean(centred ** 4))
            var_stats[t, j] = (lifted[i].mean(), centred.var(ddof=1) if samples > 1 else 0.0,
                               m4 / m2 ** 2 if m2 > 0 else np.nan)
    timing["monte_carlo_seconds"] = time.perf_counter() - started

    floor = SE_FLOOR * np.maximum(1.0, np.abs(exact))
    se = np.sqrt(mc_sd ** 2 / samples + floor ** 2)
    with np.errstate(invalid="ignore"):
        z = (exact - mc_mean) / se
    z = np.where(np.isfinite(z), z, np.inf)           # a NaN from a broken system counts as a failure

    derived = None
    if pairs:
        exact_cov = _covariances(module, exact)
        names = []
        values = np.empty((scenario.steps + 1, len(pairs)))
        for j, (a, b) in enumerate(pairs):
            i, k = covariance.index(a), covariance.index(b)
            values[:, j] = exact_cov[:, i, k]
            names.append(f"Var[{system.states[a]}]" if a == b else f"Cov[{system.states[a]},{system.states[b]}]")
        floor = SE_FLOOR * np.maximum(1.0, np.abs(values))
        derived_se = np.sqrt(derived_sd ** 2 / samples + floor ** 2)
        with np.errstate(invalid="ignore"):
            derived_z = (values - derived_mc) / derived_se
        derived = Derived(tuple(names), values, derived_mc, derived_se,
                          np.where(np.isfinite(derived_z), derived_z, np.inf))

    comparisons = int(z.size) + (int(derived.z.size) if derived is not None else 0)
    if threshold is None:
        bound = bonferroni_threshold(comparisons)
        threshold = max(DEFAULT_THRESHOLD, bound)
        rule = (f"max({DEFAULT_THRESHOLD:g}, Bonferroni z for family-wise false-alarm rate "
                f"{FAMILY_WISE_RATE:g} over {comparisons} comparisons = {bound:.2f})")
    else:
        rule = "given by --threshold"

    lin = linearise(spec, scenario)
    report_vars = []
    for j, i in enumerate(chosen):
        var = variables[i]
        e1 = [0] * len(variables)
        e1[i] = 1
        e2 = list(e1)
        e2[i] = 2
        index = {e: k for k, e in enumerate(system.exponents)}
        mean = exact[:, index[tuple(e1)]]
        second = exact[:, index[tuple(e2)]]
        lin_mean, lin_var = lifted_mean_variance(lin, var.state, var.kind)
        report_vars.append(Variable(var.name, mean, second if system.central else second - mean ** 2,
                                    var_stats[:, j, 0], var_stats[:, j, 1], var_stats[:, j, 2], lin_mean, lin_var))
    checks = []
    for c, (name, args) in enumerate(constraints):
        mean, variance = module.constraint_moments(exact, name, **params, **dict(args))
        bound = module.risk(exact, name, "cantelli", **params, **dict(args))
        stats = g_stats[:, c]
        floor_mean = SE_FLOOR * np.maximum(1.0, np.abs(mean))
        floor_var = SE_FLOOR * np.maximum(1.0, np.abs(mean)) ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            z_mean = (mean - stats[:, 0]) / np.sqrt(stats[:, 2] ** 2 + floor_mean ** 2)
            z_var = (variance - stats[:, 1]) / np.sqrt(stats[:, 3] ** 2 + floor_var ** 2)
        frequency = stats[:, 4]
        checks.append(ConstraintCheck(
            name, tuple(args), mean, variance, stats[:, 0], stats[:, 1],
            np.where(np.isfinite(z_mean), z_mean, np.inf), np.where(np.isfinite(z_var), z_var, np.inf),
            bound, frequency, np.sqrt(np.maximum(frequency * (1 - frequency), 1.0 / samples) / samples)))
    raw_digits = _raw_digits(spec, system, scenario, module, exact) if pairs else None
    return Report(spec.name, system.moments, scenario.steps, samples, seed, exact, mc_mean, se, z,
                  float(threshold), rule, tuple(report_vars), lin, timing, coordinates=system.coordinates,
                  derived=derived, raw_digits=raw_digits, constraints=tuple(checks))


def _exact_means(system: MomentSystem, row: np.ndarray) -> np.ndarray:
    """E[x_i] of every lifted variable whose mean the state holds (0 for the others), as a column."""
    means = np.zeros((len(system.states), 1))
    for k, exponents in enumerate(system.exponents):
        if sum(exponents) == 1:
            means[exponents.index(1), 0] = row[k]
    return means


def _covariances(module: types.ModuleType, trajectory: np.ndarray) -> np.ndarray:
    """The module's covariance output without its cancellation warning (verify reports digits itself)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return module.covariance(trajectory)


def significant_digits(value: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per step: the fewest significant digits of the covariance matrices `value` against `reference`,
    each entry measured against sqrt(Var_a Var_b) of the reference (16 where they agree exactly). An entry of
    a deterministic variable (reference variance 0) is measured against the largest such scale of the step,
    and a step where every variable is deterministic (a point start, before any noise has reached them) has
    no digits to lose: E[x^2] - E[x]^2 of a point is a rounding residue of 0 there, which the comparison of
    the variances with Monte Carlo judges."""
    variance = np.diagonal(reference, axis1=-2, axis2=-1)
    scale = np.sqrt(np.maximum(variance[..., :, None] * variance[..., None, :], 0.0))
    largest = np.max(scale.reshape(scale.shape[0], -1), axis=1)[:, None, None] if scale.size else scale
    scale = np.where(scale > 0, scale, largest)
    error = np.abs(value - reference)
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(scale > 0, error / np.where(scale > 0, scale, 1.0), 0.0)
    worst = np.max(relative.reshape(relative.shape[0], -1), axis=1)
    return np.clip(-np.log10(np.maximum(worst, 1e-16)), 0.0, 16.0)


def _raw_digits(spec: Spec, system: MomentSystem, scenario: Scenario, module, exact) -> Optional[np.ndarray]:
    """Digits of the raw form's covariance at each step, against the central form of the same system."""
    from ..errors import TreeringcError
    from ..pipeline import Options, build_system

    inputs = scenario.inputs if system.inputs else None
    other_central = not system.central
    try:
        other = build_system(spec, Options(form=system.form, central=other_central))
    except TreeringcError:
        return None
    twin = load_module(generated_source(other), f"{system.name}_twin")
    twin_exact = twin.propagate(twin.initial_moments(**dict(scenario.point)), scenario.steps, inputs)
    raw, central = (module, twin) if other_central else (twin, module)
    raw_exact, central_exact = (exact, twin_exact) if other_central else (twin_exact, exact)
    return significant_digits(_covariances(raw, raw_exact), _covariances(central, central_exact))


def _constraint_samples(constraint, args: Dict[str, float], lifted: np.ndarray,
                        centre: Optional[np.ndarray] = None) -> np.ndarray:
    """g per sample, from the lifted samples (cos/sin of the simulated angles) and the args' values. With the
    exact means `centre` (central coordinates), g is summed as its Taylor expansion about them, so that far
    from the origin the samples of g keep the digits the expanded polynomial (x^2 at 5e6) would cancel."""
    values = {symbol: args[symbol.name] for symbol in constraint.arg_symbols}
    total = np.zeros(lifted.shape[1])
    if centre is not None:
        point = dict(values)
        point.update({x: float(centre[i, 0]) for i, x in enumerate(constraint.generators)})
        deviations = lifted - centre
        for gamma, coefficient in taylor(constraint):
            total = total + float(coefficient.xreplace(point)) * _monomial(deviations, gamma)
        return total
    for monomial, coefficient in constraint.violation:
        total = total + float(coefficient.xreplace(values)) * _monomial(lifted, monomial)
    return total


# --- text and JSON ------------------------------------------------------------------------------------

def _number(value: float) -> str:
    """The shortest text that reads back as `value` (5000002.0 stays 5000002, not 5e+06)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _seconds(value: float) -> str:
    if value < 1e-3:
        return f"{value * 1e6:.0f} us"
    if value < 1.0:
        return f"{value * 1e3:.1f} ms"
    return f"{value:.2f} s"


def verdict(report: Report) -> str:
    t, k = report.worst
    z, name = report.worst_z, report.moments[k]
    z_derived, derived_name, derived_t = report.worst_derived
    if z_derived > z:
        z, name, t = z_derived, derived_name, derived_t
    passed = z < report.threshold
    word = "PASS" if report.passed else "FAIL"
    relation = "<" if passed else ">="
    text = (f"{word}: worst |z| = {z:.2f} ({name} at t = {t}) {relation} threshold "
            f"{report.threshold:.2f} over {report.comparisons} comparisons")
    if report.digits_lost:
        text += f"; the raw covariance keeps fewer than {MIN_RAW_DIGITS} digits (use the central form)"
    return text


def format_report(report: Report) -> str:
    lines = [f"treeringc verify {report.spec_name}: {len(report.moments)} moments x {report.steps + 1} steps "
             f"(t = 0..{report.steps}), {report.samples} Monte Carlo samples, seed {report.seed}",
             "worst moments, z = (exact - MC mean) / MC standard error:"]
    rows = [("moment", "t", "exact", "MC mean", "std err", "z")]
    for name, t, exact, mean, se, z in report.table():
        rows.append((name, str(t), f"{exact:.6g}", f"{mean:.6g}", f"{se:.3g}", f"{z:+.2f}"))
    widths = [max(len(r[c]) for r in rows) for c in range(6)]
    for row in rows:
        lines.append("  " + "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                                      for c, (cell, w) in enumerate(zip(row, widths))).rstrip())
    cost = report.cost()
    mc = report.timing.get("monte_carlo_seconds", float("nan"))
    lines.append(f"cost: exact propagation {_seconds(report.timing.get('exact_seconds', float('nan')))} "
                 f"vs Monte Carlo {_seconds(mc)} for {report.samples} samples")
    lines.append(f"  Monte Carlo needs N = (kurtosis - 1) / r^2 = {cost['samples_needed']:.3g} samples for a relative "
                 f"error r = {cost['relative_error_target']:.0%} on every output variance (kurtosis up to "
                 f"{cost['kurtosis_max']:.3g}; ~{_seconds(mc * cost['samples_needed'] / report.samples)}); "
                 f"this run: r = {cost['achieved_relative_error']:.2%}")
    for check in report.constraints:
        given = ", ".join(f"{a}={_number(v)}" for a, v in check.args)
        t = int(np.argmax(check.frequency))
        lines.append(f"constraint {check.name}{' (' + given + ')' if given else ''}: worst |z| of E[g], Var[g] = "
                     f"{check.worst_z:.2f}; Cantelli bound "
                     + ("holds" if check.bound_holds(report.threshold) else "is BELOW the Monte Carlo frequency")
                     + f" (at the highest frequency, t = {t}: bound {check.bound[t]:.4g}, frequency {check.frequency[t]:.4g})")
    z_derived, name, t = report.worst_derived
    if name is not None:
        lines.append(f"variances and covariances: worst |z| = {z_derived:.2f} ({name} at t = {t}); "
                     f"exact {report.derived.exact[t, report.derived.names.index(name)]:.6g}, "
                     f"MC {report.derived.mc[t, report.derived.names.index(name)]:.6g}")
    if report.raw_digits is not None and report.raw_digits.size:
        worst = int(np.argmin(report.raw_digits))
        digits = float(report.raw_digits[worst])
        form = "this (raw) form keeps" if report.coordinates == "raw" else "the raw form would keep"
        lines.append(f"significant digits of the covariance: {form} at least {digits:.1f} (fewest at t = {worst}; "
                     f"at t = 0..{report.steps}: " + " ".join(f"{d:.0f}" for d in _sampled(report.raw_digits)) + ")")
        if report.digits_lost:
            lines.append(f"FAIL: the raw form keeps only {digits:.1f} significant digits of a variance or covariance at t = {worst} "
                         f"(fewer than {MIN_RAW_DIGITS}): E[x^2] - E[x]^2 cancels far from the origin. Compile "
                         f"with `central: true` in the spec (or --central) for the central form, which stays exact.")
    lines.append(verdict(report))
    return "\n".join(lines) + "\n"


def _sampled(values: np.ndarray, count: int = 11) -> np.ndarray:
    """At most `count` values spread over the steps (all of them for short runs)."""
    if values.size <= count:
        return values
    return values[np.linspace(0, values.size - 1, count).astype(int)]


def _clean(value):
    """Nested lists of floats with non-finite numbers as null (JSON has no inf or NaN)."""
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def as_json(report: Report, include_timing: bool = True) -> str:
    """Every figure of the report. All but the "timing" entry is reproducible for a given seed."""
    t, k = report.worst
    data = {
        "spec": report.spec_name,
        "steps": report.steps,
        "samples": report.samples,
        "seed": report.seed,
        "moments": list(report.moments),
        "passed": report.passed,
        "threshold": report.threshold,
        "threshold_rule": report.threshold_rule,
        "comparisons": report.comparisons,
        "worst": {"moment": report.moments[k], "t": t, "z": _clean(float(report.z[t, k]))},
        "table": [dict(zip(("moment", "t", "exact", "monte_carlo_mean", "standard_error", "z"), _clean(list(row))))
                  for row in report.table()],
        "exact": _clean(report.exact),
        "monte_carlo": {"mean": _clean(report.mc_mean), "standard_error": _clean(report.mc_se)},
        "z": _clean(report.z),
        "variables": {v.name: {
            "exact": {"mean": _clean(v.exact_mean), "variance": _clean(v.exact_variance)},
            "monte_carlo": {"mean": _clean(v.mc_mean), "variance": _clean(v.mc_variance),
                            "kurtosis": _clean(v.mc_kurtosis)},
            "linearised": {"mean": _clean(v.lin_mean), "variance": _clean(v.lin_variance)},
        } for v in report.variables},
        "linearised": {"states": list(report.linearised.states), "mean": _clean(report.linearised.mean),
                       "covariance": _clean(report.linearised.covariance)},
        "cost": _clean(report.cost()),
        "coordinates": report.coordinates,
        "constraints": [{
            "name": c.name, "args": dict(c.args), "worst_z": _clean(c.worst_z),
            "bound_holds": c.bound_holds(report.threshold),
            "exact": {"mean": _clean(c.exact_mean), "variance": _clean(c.exact_variance), "cantelli": _clean(c.bound)},
            "monte_carlo": {"mean": _clean(c.mc_mean), "variance": _clean(c.mc_variance),
                            "frequency": _clean(c.frequency)},
        } for c in report.constraints],
    }
    if report.derived is not None:
        data["derived"] = {"names": list(report.derived.names), "exact": _clean(report.derived.exact),
                           "monte_carlo": _clean(report.derived.mc), "standard_error": _clean(report.derived.se),
                           "z": _clean(report.derived.z)}
    if report.raw_digits is not None:
        data["raw_significant_digits"] = _clean(report.raw_digits)
        data["raw_digits_minimum"] = MIN_RAW_DIGITS
    if include_timing:
        data["timing"] = _clean(dict(sorted(report.timing.items())))
    return json.dumps(data, indent=1, sort_keys=False) + "\n"
