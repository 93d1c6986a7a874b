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

Takes a `Spec`, its compiled `MomentSystem` and a `Scenario`; `run` gives the `Report`. This module holds the
run (the generated Python module executed in process, the Monte Carlo paths and their statistics); the options
are read by verify_options, the statistics are in verify_stats, the report and its text and JSON in
verify_report. Their public names are re-exported here.
"""
from __future__ import annotations

import math
import time
import types
from typing import Callable, Dict, List, Optional

import numpy as np

from ..algebra.constraints import lift_constraints, taylor
from ..ir.types import MomentSystem
from ..algebra.lift import lift
from .linearise import lifted_mean_variance, linearise
from ..backends.render import render
from ..errors import Location, SpecError
from ..options import Options
from .simulate import Scenario, sample_paths
from ..frontend.spec import Spec, substitute_parameters
# the parts of verify, re-exported: the command line, plot.py, the tests and docs/verify.md use them from here
from .verify_options import (DEFAULT_STEPS, OptionError, parse_constraints, parse_points,  # noqa: F401
                             read_inputs, scenario_of)
from .verify_closure import closure_check
from .verify_compare import compare_orders, mean_variance
from .verify_report import (MIN_RAW_DIGITS, TABLE_ROWS, ConstraintCheck, Derived, Report, Variable,  # noqa: F401
                            as_json, format_report, verdict)
from .verify_stats import (FAMILY_WISE_RATE, RELATIVE_ERROR_TARGET, bonferroni_threshold,  # noqa: F401
                           normal_tail, samples_needed, significant_digits)

EXIT_MISMATCH = 1            # the exit code of a failed verification
DEFAULT_SAMPLES = 20_000
DEFAULT_THRESHOLD = 5.0
SE_FLOOR = 1e-9
EXACT_REPEATS = 3


# --- the exact side: the generated Python module, in process -----------------------------------------

def generated_source(system: MomentSystem) -> str:
    """The numpy module's text, its tables inline whatever their size (it is executed from the text, with no
    file beside it to read a tables file from)."""
    (generated,) = render(system, "python", options=Options(tables_file="never"))
    return generated.content


def load_module(source: str, name: str, path: Optional[str] = None) -> types.ModuleType:
    """Execute generated Python source as a fresh module (it is our own output, not spec text); `path`, the
    file it was read from, is its __file__ (a module with a tables file reads it from beside itself)."""
    module = types.ModuleType(f"treeringc_verify_{name}")
    if path is not None:
        module.__file__ = path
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
        module = load_module(source, system.name, path)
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
        progress: Optional[Callable[[int], None]] = None, constraints=(), orders=(), options=None) -> Report:
    """Compare `system` (or `module`, its generated Python, possibly altered by a test) with Monte Carlo.

    `module` is the seam for checking that verify catches a wrong system: pass a module built by
    `load_module` from a transformed `generated_source(system)`. `orders` (an approximate closure only): the
    same closure at these orders, compiled with `options`, beside linearisation and the unscented transform
    against the same Monte Carlo (verify_compare.py).
    """
    if orders and not system.approximate:
        raise OptionError("--compare-orders", "compares the orders of an approximate closure, and this system "
                          + ("closes exactly" if system.closure is not None else "has no `closure:`"))
    timing = {}
    started = time.perf_counter()
    if module is None:
        module = load_module(generated_source(system), system.name)
    timing["load_seconds"] = time.perf_counter() - started

    inputs = scenario.inputs if system.inputs else None
    params = {"params": dict(scenario.parameters)} if system.parameters else {}
    best = math.inf
    breakdown = None
    for _ in range(EXACT_REPEATS):   # the best of a few runs: the exact side is cheap, timing noise is not
        started = time.perf_counter()
        try:
            exact = np.asarray(module.propagate(module.initial_moments(**dict(scenario.point), **params),
                                                scenario.steps, inputs, **params), dtype=np.float64)
            if exact.shape != (scenario.steps + 1, system.n_moments):
                raise ValueError(f"propagate returned shape {exact.shape}, not "
                                 f"{(scenario.steps + 1, system.n_moments)}")
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a --module file that misbehaves is a user error
            if system.approximate and isinstance(exc, ValueError) and "broke down" in str(exc):
                breakdown = str(exc)    # the closed step broke down: verify flags it, on the unchecked steps
                exact = _stepped(module, scenario, inputs, params)
                break
            where = getattr(module, "_treeringc_user_file", None)   # set by load_module_file for --module
            if where is not None:
                raise SpecError(Location(str(where)), f"the module failed: {type(exc).__name__}: {exc}") from None
            if not params or not isinstance(exc, ValueError):
                raise
            raise OptionError("--param", str(exc)) from None
        best = min(best, time.perf_counter() - started)
    # the simulation and the linearisation see the spec with the parameter values as numbers
    written, spec = spec, substitute_parameters(spec, dict(scenario.parameters))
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
        mean, variance = mean_variance(system, exact, i)
        lin_mean, lin_var = lifted_mean_variance(lin, var.state, var.kind)
        report_vars.append(Variable(var.name, mean, variance, var_stats[:, j, 0], var_stats[:, j, 1],
                                    var_stats[:, j, 2], lin_mean, lin_var))
    checks = []
    for c, (name, args) in enumerate(constraints):
        mean, variance = module.constraint_moments(exact, name, **params, **dict(args))
        bound = module.risk(exact, name, "cantelli", **params, **dict(args))
        # the bounds for every law: Cantelli, and at `order: 4` the order-4 ones
        order4 = polynomials[name].definition.order == 4
        bounds = tuple((method, module.risk(exact, name, method, **params, **dict(args)))
                       for method in ("cantelli",) + (("markov4", "moment4", "best") if order4 else ()))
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
            bound, frequency, np.sqrt(np.maximum(frequency * (1 - frequency), 1.0 / samples) / samples), bounds))
    raw_digits = _raw_digits(spec, system, scenario, module, exact) if pairs else None
    closure = closure_check(system.closure.summary, report_vars, breakdown) if system.approximate else None
    comparison = None
    if orders:
        from ..pipeline import Options, build_system

        options = options or Options(form=system.form, central=system.central)
        comparison = compare_orders(
            written, system, orders, report_vars, [variables[i] for i in chosen], scenario, spec,
            lambda other: build_system(other, options),
            lambda other: _closed(load_module(generated_source(other), f"{other.name}_order"), scenario, inputs, params))
        timing.update((f"compile_seconds[{m.label}]", m.seconds) for m in comparison.methods if m.seconds is not None)
    return Report(spec.name, system.moments, scenario.steps, samples, seed, exact, mc_mean, se, z,
                  float(threshold), rule, tuple(report_vars), lin, timing, coordinates=system.coordinates,
                  derived=derived, raw_digits=raw_digits, constraints=tuple(checks), closure=closure,
                  comparison=comparison)


def _closed(module, scenario: Scenario, inputs, params) -> np.ndarray:
    """An approximate module's trajectory; where its closed step broke down, step by step with the NaNs."""
    try:
        return np.asarray(module.propagate(module.initial_moments(**dict(scenario.point), **params),
                                           scenario.steps, inputs, **params), dtype=np.float64)
    except ValueError:
        return _stepped(module, scenario, inputs, params)


def _stepped(module, scenario: Scenario, inputs, params) -> np.ndarray:
    """The trajectory step by step, without propagate's closure check (NaN and all, for the report)."""
    rows = [np.asarray(module.initial_moments(**dict(scenario.point), **params), dtype=np.float64)]
    with np.errstate(all="ignore"):
        for t in range(scenario.steps):
            step_args = (inputs[t],) if inputs is not None else ()
            rows.append(np.asarray(module.step(rows[-1], *step_args, **params), dtype=np.float64))
    return np.array(rows)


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
