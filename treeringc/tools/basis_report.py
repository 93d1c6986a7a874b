"""`treeringc basis`: the completed basis as text or JSON."""
from __future__ import annotations

import json

from ..ir.types import MomentSystem
from ..backends.shared.terms import comment_lines


def as_dict(system: MomentSystem) -> dict:
    return {
        "name": system.name,
        "form": system.form,
        "coordinates": system.coordinates,
        "states": list(system.states),
        "declared_states": list(system.declared_states),
        "inputs": list(system.inputs),
        "moments": list(system.moments),
        "disturbance_moments": [{"moment": name, "value": value} for name, value in system.disturbance_moments],
        "input_atoms": [atom.text for atom in system.input_atoms],
        "updates": [{"moment": name, "update": system.update_text(k)} for k, name in enumerate(system.moments)],
        "constraints": [{"name": c.name, "violated_if": c.condition, "args": list(c.args), "added": list(c.added),
                         "order": c.order}
                        for c in system.constraints],
        **_parameters(system),
        **_computed(system),
        **_continuous(system),
        **_closure(system),
    }


def _closure(system: MomentSystem) -> dict:
    """Only for specs with a `closure:` setting: what it did, and each closed moment's replacement."""
    if system.closure is None:
        return {}
    c = system.closure
    return {"closure": {"method": c.method, "order": c.order, "exact": c.exact, "summary": c.summary,
                        "closed": [{"moment": name, "replaced_by": text} for name, text in c.closed],
                        "truncations": list(c.truncations),
                        **({"derived": [{"moment": name, "formula": text} for name, text in c.derived]}
                           if c.derived else {})}}


def _parameters(system: MomentSystem) -> dict:
    """Only for specs with parameters (the report of the others is unchanged)."""
    if not system.parameters:
        return {}
    return {
        "parameters": [{"name": p.name, "default": p.default, "description": p.description}
                       for p in system.parameters],
        "runtime_coefficients": [{"coefficient": system.input_atoms[j].text,
                                  "formula": system.input_atoms[j].formula,
                                  "parameters": list(system.input_atoms[j].parameters)}
                                 for j in system.prepared_atoms],
        "parameter_dependence": [{"moment": name, "parameters": list(_depends(system, k))}
                                 for k, name in enumerate(system.moments)],
        **_initial_laws(system),
    }


def _initial_laws(system: MomentSystem) -> dict:
    """The initial laws whose moments are closed forms of the parameters (absent when none is)."""
    laws = [{"law": unit.law, "parameters": list(unit.parameters)} for unit in system.initial_units if unit.outputs]
    return {"initial_law_parameters": laws} if laws else {}


def _computed(system: MomentSystem) -> dict:
    """Only for specs with run-time coefficients computed per step from the inputs (issue 24)."""
    if not system.computed_atoms:
        return {}
    return {"step_coefficients": [{"coefficient": system.input_atoms[j].text,
                                   "inputs": list(system.input_atoms[j].inputs_read),
                                   "parameters": list(system.input_atoms[j].parameters)}
                                  for j in system.computed_atoms]}


def _depends(system: MomentSystem, k: int):
    """The parameters the update of moment k depends on."""
    names = set()
    for term in system.updates[k]:
        for atom, power in zip(system.input_atoms, term.input_powers):
            if power:
                names |= set(atom.parameters)
    return tuple(p.name for p in system.parameters if p.name in names)


def _continuous(system: MomentSystem) -> dict:
    if system.time_step is None:
        return {}
    found = {"time_step": system.time_step, "notes": list(system.notes)}
    if system.rhs is not None:
        found["rhs"] = [{"moment": name, "rhs": system.rhs_text(k)} for k, name in enumerate(system.moments)]
    elif system.integrator is not None:      # the closed moment ODE the RK4 step integrates
        found["rhs"] = [{"moment": name, "rhs": system.update_text(k)} for k, name in enumerate(system.moments)]
        found["integrator"] = {"method": system.integrator.method, "substeps": system.integrator.substeps}
    elif system.exponential is not None:     # a moment ODE that reads parameters: the run-time exponential's
        found["rhs"] = [{"moment": name, "rhs": _exponential_rhs(system, k)} for k, name in enumerate(system.moments)]
        found["matrix_parameters"] = list(_matrix_parameters(system))
    return found


def _exponential_rhs(system: MomentSystem, k: int) -> str:
    """d/dt E[moment k] as the run-time exponential holds it: A(u, p) m + b(u, p), coefficients as atoms."""
    return system.terms_text(system.exponential.linear[k] + system.exponential.forcing[k])


def _matrix_parameters(system: MomentSystem):
    """The parameters the matrix A of the run-time exponential reads (through its prepared atoms)."""
    names = {name for terms in system.exponential.linear for term in terms
             for atom, power in zip(system.input_atoms, term.input_powers) if power for name in atom.parameters}
    return tuple(p.name for p in system.parameters if p.name in names)


def as_json(system: MomentSystem) -> str:
    return json.dumps(as_dict(system), indent=2) + "\n"


def as_text(system: MomentSystem) -> str:
    coordinates = ", central coordinates" if system.central else ""
    lines = [f"{system.name}: {len(system.moments)} moments ({system.form} form{coordinates}) over "
             f"{', '.join(system.states)}"]
    width = len(str(len(system.moments) - 1))
    lines += [f"  {line}" for note in system.notes for line in comment_lines(note, 96)]
    if system.closure is not None:
        lines += [f"  {line}" for line in comment_lines(system.closure.summary, 96)]
        if system.closure.closed:
            lines.append("closed moments (replaced in every update by the kept moments):")
            lines += [f"  {name} = {text}" for name, text in system.closure.closed]
        lines += [f"  truncated: {text}" for text in system.closure.truncations]
        if system.closure.derived:
            lines.append("derived moments (computed from the moments before each step):")
            lines += [f"  {name} = {text}" for name, text in system.closure.derived]
    if system.rhs is not None:
        lines.append("moment ODE (Ito):")
        lines += [f"  {k:>{width}}  d/dt E[{name}] = {system.rhs_text(k)}" for k, name in enumerate(system.moments)]
        lines.append(f"exact step over dt = {system.time_step!r}:")
    elif system.exponential is not None:
        reads = ", ".join(_matrix_parameters(system))
        lines.append("moment ODE (Ito)" + (f", its matrix A reading the parameters {reads}:" if reads else ":"))
        lines += [f"  {k:>{width}}  d/dt E[{name}] = {_exponential_rhs(system, k)}"
                  for k, name in enumerate(system.moments)]
        lines.append(f"exact step over dt = {system.time_step!r}: the exponential of the moment ODE, taken at run "
                     "time (see the note above)")
    elif system.integrator is not None:     # the updates are the closed dm/dt, which the step integrates
        lines.append(f"closed moment ODE (Ito), integrated over dt = {system.time_step!r} by "
                     f"{system.integrator.description}:")
    elif system.time_step is not None:
        lines.append(f"Euler-Maruyama step over dt = {system.time_step!r}:")
    for k, name in enumerate(system.moments if system.rhs is not None or system.exponential is None else ()):
        shown = name if system.central else f"E[{name}]"
        if system.integrator is not None:
            lines.append(f"  {k:>{width}}  d/dt {shown} = {system.update_text(k)}")
        else:
            lines.append(f"  {k:>{width}}  {shown}' = {system.update_text(k)}")
    if system.disturbance_moments:
        lines.append("disturbance moments:")
        lines += [f"  {name} = {value!r}" for name, value in system.disturbance_moments]
    for c in system.constraints:
        added = ", ".join(f"E[{name}]" for name in c.added) or "nothing (the basis had every moment)"
        if c.order == 4:    # the order-4 requests: their count, since the closure they pull in is the cost
            added = f"{len(c.added)} requested moments for E[g]..E[g^4] (order 4): {added}"
        lines.append(f"constraint {c.name} (violated if {c.condition}): added {added}")
    if system.computed_atoms:
        lines.append("run-time coefficients (computed once per step from the inputs, shared by every term):")
        for j in system.computed_atoms:
            atom = system.input_atoms[j]
            lines.append(f"  {atom.text}  <- {', '.join(atom.inputs_read + atom.parameters)}")
    if system.parameters:
        lines.append("parameters (default): " + ", ".join(f"{p.name} ({p.default!r})" for p in system.parameters))
        lines.append("run-time coefficients (computed once per call from the parameters):" if system.prepared_atoms
                     else "run-time coefficients computed once per call: none")
        for j in system.prepared_atoms:
            atom = system.input_atoms[j]
            formula = f" = {atom.formula}" if atom.formula != atom.text else ""
            lines.append(f"  {atom.text}{formula}  <- {', '.join(atom.parameters)}")
        lines.append("updates depending on parameters:")
        for k, name in enumerate(system.moments):
            depends = _depends(system, k)
            if depends:
                lines.append(f"  E[{name}]' <- {', '.join(depends)}")
        laws = _initial_laws(system).get("initial_law_parameters", [])
        lines += ["initial laws depending on parameters (their moments computed once per call):"] if laws else []
        lines += [f"  {law['law']}  <- {', '.join(law['parameters'])}" for law in laws]
    return "\n".join(lines) + "\n"
