"""The IR's initial moments: from each state's law (or point), the spec's joint laws, and the normal start.

Takes the lifted system and its completion (the basis, raw or central); gives per declared state the moments
it needs and their values (`initial_states`, with the basis entries as products of them), and the
factorisation over the spec's independent laws and over the independent groups (`initial_units_and_groups`:
InitialUnit, InitialGroup with its closed-form program for a normal start given at run time, GaussianStart,
and the default start when every law is numeric). A law that depends on parameters gives SymPy closed forms,
evaluated at run time. In central coordinates the values are means (keys of order 1) and central moments.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Dict, List, Tuple

import mpmath
import sympy

from ..budget import watched as _watched
from ..algebra.central import (central_closed_form, central_law_moment, joint_central_moment,
                               symbolic_central_law_moment)
from ..algebra.dependence import initial_groups
from ..algebra.lift import LiftedSystem
from ..algebra.treering import Completion
from ..errors import SpecError
from ..frontend.expr import parameters_of
from ..laws.distributions import WORKING_DIGITS, NoRunTimeClosedForm, symbolic_mixed_moment
from ..laws.gaussian import JointLaw, closed_form, cov_symbol, joint_moment, mean_symbol
from ..laws.moment_values import law_is_parametric, law_moment_mp
from .runtime import runtime_program
from .types import GaussianStart, InitialGroup, InitialState, InitialUnit, central_zero


def initial_states(system: LiftedSystem, completion: Completion):
    """Per declared state, the keys the basis needs and their values under its law (`InitialState`); per basis
    entry, its factors (state, index into that state's `needed`), None for a central entry that starts at 0;
    and the (output, closed form) pairs of the laws that depend on parameters (evaluated at run time)."""
    spec = system.spec
    basis, central = completion.basis, completion.coordinates == "central"
    parametric = bool(spec.parameters)
    outputs: List[Tuple[str, sympy.Expr]] = []
    per_state = {name: [] for name in spec.state_names}
    raw_factors = []
    for exponents in basis:
        factors = {}
        for var, e in zip(system.variables, exponents):
            if not e:
                continue
            current = factors.get(var.state, (0, 0) if var.kind != "poly" else (0,))
            if var.kind == "poly":
                current = (e,)
            elif var.kind == "cos":
                current = (e, current[1])
            else:
                current = (current[0], e)
            factors[var.state] = current
        raw_factors.append(factors)
        for state, key in factors.items():
            if key not in per_state[state]:
                per_state[state].append(key)
    states = []
    for name in spec.state_names:
        needed = tuple(sorted(per_state[name]))
        law = spec.initial_law_of(name)
        kind = "angle" if name in system.angles else "poly"
        if isinstance(law, JointLaw) and law.is_parametric:
            # its moments are closed forms of its unit (initial_units_and_groups), read by no state's record
            states.append(InitialState(name, name in system.angles, needed, law.describe(), None))
            continue
        if isinstance(law, JointLaw):
            # the marginal of the joint law: the joint moment with every other state's exponent 0
            kinds, order = _joint_order(law, spec, system)
            moment = joint_central_moment if central else joint_moment
            values = tuple(float(moment(*_declared(law, order), kinds, _embed(key, name, order, kinds)))
                           for key in _watched(needed, f"computing the initial moments of '{name}'"))
        elif parametric and law is not None and law_is_parametric(law):
            names_out = []
            for key in _watched(needed, f"computing the initial moments of '{name}'"):
                names_out.append(f"l{len(outputs)}")
                value = (symbolic_central_law_moment(law, kind, key, name) if central
                         else _symbolic_law_moment(law, kind, key, name))
                outputs.append((names_out[-1], value))
            states.append(InitialState(name, name in system.angles, needed, _describe(law), None,
                                       tuple(names_out)))
            continue
        else:
            values = None
            if law is not None:
                moment = (lambda law_, kind_, key_: central_law_moment(law_, kind_, key_)) if central else law_moment_mp
                values = tuple(law_double(moment(law, kind, key), law, _initial_name(name, kind, key))
                               for key in _watched(needed, f"computing the initial moments of '{name}'"))
        states.append(InitialState(name, name in system.angles, needed, law.describe() if law else None, values))
    position = {name: i for i, name in enumerate(spec.state_names)}
    initial_factors = tuple(
        tuple((position[s], states[position[s]].needed.index(key)) for s, key in
              sorted(f.items(), key=lambda item: position[item[0]]))
        for f in raw_factors)
    if central:
        # A central entry of order >= 2 with one state's part of order 1 vanishes (states start independent).
        initial_factors = tuple(
            None if sum(e) > 1 and any(sum(states[i].needed[j]) == 1 for i, j in factors) else factors
            for e, factors in zip(basis, initial_factors))
    return tuple(states), initial_factors, tuple(outputs)



def initial_units_and_groups(system: LiftedSystem, completion: Completion, states, law_outputs):
    """The initial moments factored over the spec's independent laws (for its own laws and points) and over
    the independent groups (for a normal start given at run time), with the closed forms of the latter. In
    central coordinates the values are means (keys of order 1) and central moments, and an entry with a
    factor of order 1 is 0 (`central_zero`). `states` and `law_outputs` are what `initial_states` gives; the
    closed forms of the joint laws that depend on parameters are appended to the latter, which is returned
    last."""
    law_outputs = list(law_outputs)
    spec = system.spec
    basis, central = completion.basis, completion.coordinates == "central"
    position = {name: i for i, name in enumerate(spec.state_names)}
    groups = initial_groups(spec)
    units, unit_laws = [], []
    for name in spec.state_names:
        law = spec.initial_law_of(name)
        if isinstance(law, JointLaw):
            if name == next(n for n in spec.state_names if n in law.states):
                order = tuple(n for n in spec.state_names if n in law.states)
                units.append(order)
                unit_laws.append(_declared(law, order)[0])
        else:
            units.append((name,))
            unit_laws.append(law)

    slot = {"poly": 0, "cos": 0, "sin": 1}
    variables = system.variables

    def blank(name):
        return [0, 0] if name in system.angles else [0]

    def factorise(parts):
        """Per basis moment, its nonzero keys on each part (only its nonzero exponents are visited: a
        thousand chained states would otherwise cost basis x parts x variables)."""
        part_of = {name: u for u, names in enumerate(parts) for name in names}
        seen = [set() for _ in parts]
        rows = []
        for exponents in _watched(basis, "factoring the initial moments over the independent laws"):
            touched: Dict[int, Dict[str, list]] = {}
            for var, e in zip(variables, exponents):
                u = part_of.get(var.state) if e else None
                if u is not None:
                    touched.setdefault(u, {}).setdefault(var.state, blank(var.state))[slot[var.kind]] = e
            row = []
            for u in sorted(touched):
                key = tuple(v for name in parts[u] for v in touched[u].get(name, blank(name)))
                seen[u].add(key)
                row.append((u, key))
            rows.append(row)
        needed = [tuple(sorted(keys)) for keys in seen]
        where = [{key: i for i, key in enumerate(keys)} for keys in needed]
        return needed, tuple(tuple((u, where[u][key]) for u, key in row) for row in rows)

    unit_needed, law_factors = factorise(units)
    group_needed, group_factors = factorise(groups)
    laws, exact = [], []
    for names, law, needed in zip(units, unit_laws, unit_needed):
        kinds = _kinds(system, names)
        values, outputs = None, ()
        state = states[position[names[0]]]
        if state.law_outputs:          # a state's own law that depends on parameters
            assert state.needed == needed
            outputs = state.law_outputs
        elif isinstance(law, JointLaw) and law.is_parametric:
            outputs = tuple(f"l{len(law_outputs) + j}" for j in range(len(needed)))
            law_outputs += zip(outputs, joint_closed_forms(law, kinds, needed, central))
        elif law is not None:
            if isinstance(law, JointLaw):
                moment = joint_central_moment if central else joint_moment
                values = tuple(moment(law, kinds, key) for key in _watched(needed, f"computing the initial "
                                                                            f"moments of '{law.name}'"))
            else:
                moment = central_law_moment if central else law_moment_mp
                values = tuple(moment(law, kinds[0], key) for key in _watched(needed, f"computing the initial "
                                                                               f"moments of '{names[0]}'"))
        exact.append(values)
        laws.append(InitialUnit(tuple(position[n] for n in names), law.name if isinstance(law, JointLaw) else None,
                               law.describe() if law is not None else None, needed,
                               tuple(float(v) for v in values) if values is not None else None,
                               None if outputs else _law_gaussian(law, kinds), outputs,
                               _parameters_read(law_outputs, outputs)))
    group_records = []
    for names, needed in zip(groups, group_needed):
        kinds = _kinds(system, names)
        inside = tuple(u for u, unit in enumerate(units) if unit[0] in names)
        k = len(names)
        inputs = [(f"mean{i}", mean_symbol(i)) for i in range(k)]
        inputs += [(f"cov{i}_{j}", cov_symbol(i, j)) for i in range(k) for j in range(i, k)]
        form = central_closed_form if central else closed_form
        what = f"deriving the normal start's closed forms over {', '.join(names)}"
        program = runtime_program(inputs, [(f"e{j}", form(kinds, key)) for j, key in
                                           enumerate(_watched(needed, what))])
        group_records.append(InitialGroup(tuple(position[n] for n in names), kinds, needed, inside, program))
    gaussian = _gaussian_start(spec, groups)
    default = None
    if all(exact[u] is not None for row in law_factors for u, _ in row):
        with mpmath.workdps(WORKING_DIGITS):
            default = tuple(0.0 if central and central_zero(e, [unit_needed[u][j] for u, j in row])
                            else float(mpmath.fprod([exact[u][j] for u, j in row]))
                            for e, row in _watched(zip(basis, law_factors), "multiplying the default start"))
    return tuple(laws), law_factors, tuple(group_records), group_factors, default, gaussian, tuple(law_outputs)


def _parameters_read(law_outputs, outputs) -> Tuple[str, ...]:
    """The parameters the closed forms `outputs` (names in `law_outputs`) read, sorted."""
    wanted = set(outputs)
    return tuple(sorted({p for name, value in law_outputs if name in wanted for p in parameters_of(value)}))


def joint_closed_forms(law: JointLaw, kinds, needed, central: bool):
    """The moments `needed` of an mvnormal whose entries depend on parameters (its states in declared order):
    the closed forms of the normal start (raw, or central without subtracting large numbers) with the law's
    mean and covariance written in."""
    (component,) = law.components
    k = len(kinds)
    entries = {mean_symbol(i): component.mean[i] for i in range(k)}
    entries.update({cov_symbol(i, j): component.cov[i][j] for i in range(k) for j in range(i, k)})
    form = central_closed_form if central else closed_form
    return [form(kinds, key).xreplace(entries)
            for key in _watched(needed, f"deriving the closed forms of the joint law '{law.name}'")]



def law_double(value, law, what: str) -> float:
    """A law's moment as a double, or an error at the law when no double holds it."""
    result = float(value)
    if not math.isfinite(result):
        raise SpecError(law.location, f"{what} is {mpmath.nstr(mpmath.mpf(value), 3)}, "
                        f"outside the range of a double", "rescale the model (choose units in which its numbers "
                        "are moderate)")
    return result


def _initial_name(state: str, kind: str, key) -> str:
    if kind == "poly":
        return f"the initial moment E[{state}^{key[0]}]"
    return f"the initial moment E[cos({state})^{key[0]}*sin({state})^{key[1]}]"


def _kinds(system: LiftedSystem, names) -> Tuple[str, ...]:
    return tuple("angle" if name in system.angles else "poly" for name in names)


def _joint_order(law: JointLaw, spec, system: LiftedSystem):
    """The joint law's states in declared order, and their kinds."""
    order = tuple(name for name in spec.state_names if name in law.states)
    return _kinds(system, order), order


def _declared(law: JointLaw, order):
    """The law with its states permuted from `of` order into declared order (`order`)."""
    permutation = [law.states.index(name) for name in order]
    components = tuple(type(c)(c.weight, tuple(c.mean[i] for i in permutation),
                               tuple(tuple(c.cov[i][j] for j in permutation) for i in permutation))
                       for c in law.components)
    return (JointLaw(law.name, law.family, tuple(order), components, law.location),)


def _embed(key, name, order, kinds):
    """A single state's key as a key over the states `order` (zeros elsewhere)."""
    out = []
    for other, kind in zip(order, kinds):
        width = 2 if kind == "angle" else 1
        out += list(key) if other == name else [0] * width
    return tuple(out)


def _law_gaussian(law, kinds):
    """A law as (mean, covariance) when it is a normal (a point is one with covariance 0)."""
    if isinstance(law, JointLaw):
        if law.family != "mvnormal" or law.is_parametric:
            return None
        c = law.components[0]
        return tuple(float(v) for v in c.mean), tuple(tuple(float(v) for v in row) for row in c.cov)
    if law is None or law.family not in ("normal", "point"):
        return None
    if law.family == "point":
        return (float(law["value"]),), ((0.0,),)
    return (float(law["mean"]),), ((float(law["var"]),),)



def _gaussian_start(spec, groups) -> GaussianStart:
    """How the C and C++ normal start binds each group's closed forms: its normal states' entries of mean and
    cov, and for the other states the point (mean the value, covariance 0)."""
    joint = {name for law in spec.initial_groups for name in law.states}
    normal = tuple(name for name in spec.state_names if name in joint or not joint)
    rest = tuple(name for name in spec.state_names if name not in normal)
    where = {name: a for a, name in enumerate(normal)}
    group_of = {name: g for g, names in enumerate(groups) for name in names}
    bindings = []
    for names in groups:
        binding = []
        for i, name in enumerate(names):
            binding.append((f"mean{i}", ("mean", where[name]) if name in where else ("rest", rest.index(name))))
        for i, name in enumerate(names):
            for j, other in enumerate(names[i:], i):
                if name in where and other in where:
                    binding.append((f"cov{i}_{j}", ("cov",) + tuple(sorted((where[name], where[other])))))
                else:
                    binding.append((f"cov{i}_{j}", ("zero",)))
        bindings.append(tuple(binding))
    independent = tuple((a, b) for a in _watched(range(len(normal)), "pairing the normal start's independent states")
                        for b in range(a + 1, len(normal)) if group_of[normal[a]] != group_of[normal[b]])
    position = {name: i for i, name in enumerate(spec.state_names)}
    return GaussianStart(tuple(position[n] for n in normal), tuple(position[n] for n in rest), independent,
                         tuple(bindings))


def _describe(law) -> str:
    return law.describe().replace("**", "^")


def _symbolic_law_moment(law, kind: str, key, state: str) -> sympy.Expr:
    try:
        if kind == "poly":
            return symbolic_mixed_moment(law, key[0])
        return symbolic_mixed_moment(law, 0, ((Fraction(1), key[0], key[1]),))
    except NoRunTimeClosedForm as exc:
        raise SpecError(law.location, f"{exc.family} initial law of '{state}': {exc.reason}, so '{exc.key}' "
                        f"cannot depend on a parameter here", "give numbers for this law") from None

