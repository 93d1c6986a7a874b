"""Stage 1: load and validate a spec into a frozen `Spec`, keeping source positions for later errors.

Takes the bytes of a YAML spec (a file, standard input or a string); gives a `Spec` whose every value remembers
its FILE:LINE:COL, or raises TreeringcError with the source attached. The reading is done section by section by
treeringc.frontend.reader (read_nodes, read_dynamics, read_laws, read_requests); the types and the format's keys
are defined in treeringc.frontend.spec_types and re-exported here, which is where the rest of treeringc imports
them from. `substitute_parameters` folds a spec's run-time parameters into numbers.
"""
from __future__ import annotations

import os
from typing import Dict, Optional

import sympy

from ..errors import Location, SpecError, TreeringcError
from ..laws.distributions import Law
from ..laws.gaussian import GaussianComponent, JointLaw
from ..options import FORMS  # noqa: F401 - re-exported
from .expr import DEFAULT_LIMITS, Limits
from .reader import read_spec
# re-exported: the rest of treeringc, the tests and the benchmarks import the types from here
from .spec_types import (CLOSURE_METHODS, CONSTRAINT_KEYWORDS, DISCRETISATIONS, FORMAT_VERSION, REQUIRED_KEYS, TIME_KEYS,  # noqa: F401
                         TOP_LEVEL_KEYS, ConstraintDef, ContinuousTime, Located, Outputs, ParameterDef, Spec,
                         SpecSource, StateDef, ClosureDef)
from .yamltree import MAX_SPEC_BYTES, content_digest, parse_yaml  # noqa: F401 - MAX_SPEC_BYTES re-exported


def load_spec(path: str, limits: Limits = DEFAULT_LIMITS, form: Optional[str] = None) -> Spec:
    """Read and validate the spec at `path` ('-' is standard input)."""
    if path == "-":
        data, display = _read_stdin(limits.max_spec_bytes), "<stdin>"
    else:
        display = path
        try:
            with open(path, "rb") as handle:
                data = handle.read(limits.max_spec_bytes + 1)
        except OSError as exc:
            raise SpecError(Location(path, 1, 1), f"cannot read spec: {exc.strerror}") from None
    return load_spec_text(data, display, limits, form)


def _read_stdin(max_bytes: int) -> bytes:
    """At most the size limit + 1 bytes of standard input (closed or unreadable: a user error)."""
    import sys

    stream = getattr(sys.stdin, "buffer", None)
    try:
        if stream is None:
            raise OSError(0, "it is closed")
        return stream.read(max_bytes + 1)
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "it is closed"
        raise SpecError(Location("<stdin>", 1, 1), f"cannot read the spec from standard input: {reason}") from None


def load_spec_text(data: bytes, filename: str, limits: Limits = DEFAULT_LIMITS, form: Optional[str] = None) -> Spec:
    try:
        root = parse_yaml(data, filename, limits.max_spec_bytes)
        # The digest covers the content, not comments or layout (see yamltree.content_digest).
        source = SpecSource(os.path.basename(filename), content_digest(root))
        return read_spec(root, limits, source, form)
    except TreeringcError as exc:
        if len(data) <= limits.max_spec_bytes:
            exc.attach_source(filename, data.decode("utf-8", errors="replace"))
        raise


def substitute_parameters(spec: Spec, values: Dict[str, float]) -> Spec:
    """`spec` with each parameter replaced by its value in `values` (or its default) as an exact number: the
    folded spec, which a simulation of the original system reads."""
    if not spec.parameters:
        return spec
    from dataclasses import replace

    mapping = {p.symbol: sympy.Rational(values[p.name]) if p.name in values else p.default for p in spec.parameters}

    def law_at(law: Law) -> Law:
        params = tuple((key, tuple(v.xreplace(mapping) for v in value) if isinstance(value, tuple)
                        else sympy.sympify(value).xreplace(mapping)) for key, value in law.params)
        return Law(law.family, params, law.location)

    def joint_at(law: JointLaw) -> JointLaw:
        components = tuple(GaussianComponent(c.weight, tuple(v.xreplace(mapping) for v in c.mean),
                                             tuple(tuple(v.xreplace(mapping) for v in row) for row in c.cov))
                           for c in law.components)
        return JointLaw(law.name, law.family, law.states, components, law.location)

    def located_at(located):
        return None if located is None else replace(located, expr=located.expr.xreplace(mapping))

    # a continuous-time state's drift and diffusion too (the SDE simulation reads them)
    states = tuple(replace(s, update=located_at(s.update), drift=located_at(s.drift),
                           diffusion=tuple((w, located_at(located)) for w, located in s.diffusion))
                   for s in spec.states)
    constraints = tuple(replace(c, violation=replace(c.violation, expr=c.violation.expr.xreplace(mapping)))
                        for c in spec.constraints)
    return replace(spec, states=states, parameters=(), constraints=constraints,
                   disturbances=tuple((name, law_at(law)) for name, law in spec.disturbances),
                   initial=tuple((name, law_at(law)) for name, law in spec.initial),
                   initial_groups=tuple(joint_at(law) for law in spec.initial_groups))
