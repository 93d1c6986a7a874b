"""`treeringc basis`: the completed basis as text or JSON."""
from __future__ import annotations

import json

from .ir import MomentSystem


def as_dict(system: MomentSystem) -> dict:
    return {
        "name": system.name,
        "form": system.form,
        "states": list(system.states),
        "declared_states": list(system.declared_states),
        "inputs": list(system.inputs),
        "moments": list(system.moments),
        "disturbance_moments": [{"moment": name, "value": value} for name, value in system.disturbance_moments],
        "input_atoms": [atom.text for atom in system.input_atoms],
        "updates": [{"moment": name, "update": system.update_text(k)} for k, name in enumerate(system.moments)],
        "constraints": [{"name": c.name, "violated_if": c.condition, "args": list(c.args), "added": list(c.added)}
                        for c in system.constraints],
    }


def as_json(system: MomentSystem) -> str:
    return json.dumps(as_dict(system), indent=2) + "\n"


def as_text(system: MomentSystem) -> str:
    lines = [f"{system.name}: {len(system.moments)} moments ({system.form} form) over "
             f"{', '.join(system.states)}"]
    width = len(str(len(system.moments) - 1))
    for k, name in enumerate(system.moments):
        lines.append(f"  {k:>{width}}  E[{name}]' = {system.update_text(k)}")
    if system.disturbance_moments:
        lines.append("disturbance moments:")
        lines += [f"  {name} = {value!r}" for name, value in system.disturbance_moments]
    for c in system.constraints:
        added = ", ".join(f"E[{name}]" for name in c.added) or "nothing (the basis had every moment)"
        lines.append(f"constraint {c.name} (violated if {c.condition}): added {added}")
    return "\n".join(lines) + "\n"
