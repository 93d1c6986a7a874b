"""Stage 3: infer which lifted variables may be dependent, instead of asking for a dependence graph.

Each declared state carries the set of independent sources that can reach it: its own initial law (or its
initial group's, see `initial_groups`) and every disturbance in its update, closed under the updates to a fixed point. Since
disturbances are fresh each step, one label per disturbance over-approximates every time step, which keeps
the result sound. Groups of variables with disjoint source sets are functions of disjoint sets of
independent sources, hence mutually (not just pairwise) independent.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Dict, FrozenSet, Tuple

from .. import budget
from ..budget import watched as _watched
from .lift import LiftedSystem
from ..frontend.spec import Spec


def initial_groups(spec: Spec) -> Tuple[Tuple[str, ...], ...]:
    """The declared states partitioned into groups that are mutually independent at t = 0: the `dependent`
    groups and the states of each joint initial law (mvnormal, mixture), overlapping groups merged, every
    other state alone. States in declared order within a group, groups by their first state."""
    order = {name: i for i, name in enumerate(spec.state_names)}
    parent = {name: name for name in spec.state_names}

    def find(name):
        while parent[name] != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    for group in list(spec.dependent) + [law.states for law in spec.initial_groups]:
        for name in group[1:]:
            a, b = find(group[0]), find(name)
            if a != b:
                parent[max(a, b, key=order.get)] = min(a, b, key=order.get)
    members: Dict[str, list] = {}
    for name in spec.state_names:
        members.setdefault(find(name), []).append(name)
    return tuple(tuple(group) for group in sorted(members.values(), key=lambda g: order[g[0]]))


@dataclass(frozen=True)
class Dependence:
    sources: Tuple[FrozenSet[str], ...]        # per lifted variable
    dependent: Tuple[Tuple[bool, ...], ...]    # dependent[i][j]: variables i and j may be dependent

    def components(self, exponents: Tuple[int, ...]) -> Tuple[Tuple[int, ...], ...]:
        """Split a monomial into mutually independent factors (exponent tuples), in a canonical order."""
        present = [i for i, e in enumerate(exponents) if e]
        parent = {i: i for i in present}

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for a_pos, a in enumerate(present):
            for b in present[a_pos + 1:]:
                if self.dependent[a][b]:
                    parent[find(b)] = find(a)
        groups: Dict[int, list] = {}
        for i in present:
            groups.setdefault(find(i), []).append(i)
        factors = []
        for members in sorted(groups.values()):
            factor = [0] * len(exponents)
            for i in members:
                factor[i] = exponents[i]
            factors.append(tuple(factor))
        return tuple(factors)


def infer_dependence(system: LiftedSystem) -> Dependence:
    spec = system.spec
    group_of = {name: f"initial:{'+'.join(group)}" for group in initial_groups(spec) for name in group}
    labels = {s.name: {group_of[s.name]} for s in spec.states}
    readers: Dict[str, set] = {s.name: set() for s in spec.states}    # state -> the states whose update reads it
    n_vars = len(system.variables)
    dist_offset = n_vars
    for var, update in zip(system.variables, system.updates):
        budget.check(f"finding what the update of '{var.name}' reads")
        for monomial in update.itermonoms():
            for i in range(n_vars):
                if monomial[i]:
                    readers[system.variables[i].state].add(var.state)
            for j, atom in enumerate(system.disturbance_atoms):
                if monomial[dist_offset + j]:
                    labels[var.state].add(f"disturbance:{atom.disturbance}")
    # Sources as bit masks (one bit per label), closed under "reads" by a FIFO work list: a state is queued
    # again only when a state it reads gained a source, so a chain x1 <- x0, x2 <- x1, ... takes one pass.
    names = sorted(set().union(*labels.values()))
    bit = {label: 1 << k for k, label in enumerate(names)}
    masks = {state: sum(bit[label] for label in found) for state, found in labels.items()}
    pending = deque(spec.state_names)
    queued = set(pending)
    while pending:
        name = pending.popleft()
        queued.discard(name)
        for reader in readers[name]:
            if masks[name] & ~masks[reader]:
                masks[reader] |= masks[name]
                if reader not in queued:
                    queued.add(reader)
                    pending.append(reader)
    per_var_masks = [masks[v.state] for v in system.variables]
    per_var = tuple(frozenset(label for label in names if bit[label] & m) for m in per_var_masks)
    matrix = tuple(tuple(bool(a & b) for b in per_var_masks)
                   for a in _watched(per_var_masks, "tabulating which variables depend on each other"))
    return Dependence(per_var, matrix)
