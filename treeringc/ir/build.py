"""The IR's assembly: a completed moment basis and everything around it as one `MomentSystem`.

Takes the lifted system, its completion (basis, updates, raw or central coordinates), the disturbance moments,
and the lifted constraints and dependence; gives the `MomentSystem` every backend reads. The parts come from
their own builders: the step (treeringc.ir.step, or ir.parameters for a spec with run-time parameters), the
initial moments (ir.initial), the constraint terms (ir.constraints); central coordinates add the conversions
to and from the raw moments here. A continuous-time spec's notes and exponential are added by the pipeline
(ir.continuous).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

from .._version import __version__
from ..algebra.central import CentralAlgebra, central_name, from_raw_polynomials, to_raw_polynomials
from ..algebra.constraints import Constraints
from ..algebra.dependence import Dependence
from ..algebra.lift import LiftedSystem
from ..algebra.treering import Completion, moment_name
from ..laws.moment_values import DisturbanceMoments
from .constraints import constraint_moments
from .fold import fold_step
from .initial import initial_states, initial_units_and_groups, law_double
from .parameters import needs_runtime_coefficients, runtime_parameters
from .step import float_terms, folded_atom
from .types import MomentSystem, Term


def build_ir(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments,
             constraints: Optional[Constraints] = None, dependence: Optional[Dependence] = None) -> MomentSystem:
    """The IR of a completion. With run-time parameters, parameter-dependent coefficients and disturbance
    moments become prepared atoms, computed by the `prepare` program; everything else is folded as without."""
    spec = system.spec
    parameters = runtime_parameters(system, completion) if needs_runtime_coefficients(system, completion) else None
    if parameters is not None and not (spec.time is not None and spec.time.discretise == "exact"):
        # (an exact SDE's run-time exponential bounds ||A(u)|| from the atoms of each term: left unfolded)
        parameters = fold_step(parameters)
    if parameters is None:
        input_atoms = tuple(folded_atom(atom, spec.inputs) for atom in system.input_atoms)
        updates = tuple(float_terms(terms) for terms in completion.updates)
    else:
        input_atoms, updates = parameters.input_atoms, parameters.updates
    states, factors, parametric_laws = initial_states(system, completion)
    *starts, parametric_laws = initial_units_and_groups(system, completion, states, parametric_laws)
    ir = _assemble(system, completion, disturbances, input_atoms, updates, states, factors, starts, constraints,
                   dependence)
    return ir if parameters is None else replace(ir, **parameters.fields(parametric_laws))


def _assemble(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments, input_atoms, updates,
              initial_states, initial_factors, starts, constraints: Optional[Constraints],
              dependence: Optional[Dependence]) -> MomentSystem:
    """The MomentSystem of a step (`input_atoms`, `updates`), the initial states' records and factors, and the
    starts' units and groups (`initial_units_and_groups`)."""
    spec = system.spec
    names = system.names
    central = completion.coordinates == "central"
    laws, law_factors, groups, group_factors, default, gaussian = starts
    index = {e: i for i, e in enumerate(completion.basis)}
    extra = {}
    if central:
        extra = _central_fields(system, completion, dependence)
        initial_factors = tuple(() if factors is None else factors for factors in initial_factors)

    def unit(*positions):
        e = [0] * len(names)
        for p in positions:
            e[p] += 1
        return index[tuple(e)]

    cov = system.covariance_vars
    return MomentSystem(
        name=spec.name,
        description=spec.description,
        version=__version__,
        source_name=spec.source.display_name,
        source_sha256=spec.source.sha256,
        form=completion.form,
        declared_states=spec.state_names,
        states=names,
        inputs=spec.inputs,
        moments=tuple((central_name if central else moment_name)(e, names) for e in completion.basis),
        exponents=completion.basis,
        input_atoms=input_atoms,
        updates=updates,
        disturbance_moments=_disturbance_values(system, completion, disturbances),
        initial_states=initial_states,
        initial_factors=initial_factors,
        initial_units=laws,
        initial_unit_factors=law_factors,
        initial_groups=groups,
        initial_group_factors=group_factors,
        initial_default=default,
        gaussian_start=gaussian,
        mean_vars=tuple(names[i] for i in system.mean_vars),
        mean_index=tuple(unit(i) for i in system.mean_vars),
        covariance_vars=tuple(names[i] for i in cov),
        covariance_mean_index=tuple(unit(i) for i in cov),
        covariance_index=tuple(tuple(unit(a, b) for b in cov) for a in cov),
        constraints=constraint_moments(constraints, dependence, completion, names, spec.parameters),
        **extra,
    )


def _disturbance_values(system: LiftedSystem, completion: Completion, disturbances: DisturbanceMoments):
    """(name, double) of each disturbance moment the updates read; an error at the law when no double holds it."""
    values = []
    for w, v in completion.disturbance_moments:
        name = disturbances.name(system, w)
        values.append((name, law_double(v, disturbances.law_of(w), "the disturbance moment " + name)))
    return tuple(values)


def _central_fields(system: LiftedSystem, completion: Completion, dependence: Dependence) -> dict:
    """The central coordinates' fields: the raw name of each entry and the conversions both ways."""
    algebra = CentralAlgebra(dependence, completion.form)

    def terms(polynomials):
        return tuple(tuple(Term(float(c), (), factors) for c, factors in polynomial) for polynomial in polynomials)

    return {
        "coordinates": "central",
        "raw_moments": tuple(moment_name(e, system.names) for e in completion.basis),
        "to_raw": terms(to_raw_polynomials(completion.basis, algebra)),
        "from_raw": terms(from_raw_polynomials(completion.basis, algebra)),
    }
