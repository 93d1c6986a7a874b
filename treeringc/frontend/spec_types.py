"""The frozen types a spec is read into, and the keys of the spec format.

Takes nothing; gives `Spec` and its parts (Located, StateDef, ContinuousTime, Outputs, ParameterDef,
ConstraintDef, SpecSource) and the format's constants (FORMAT_VERSION, TOP_LEVEL_KEYS, REQUIRED_KEYS, ...), which
the readers (treeringc.frontend.reader and its read_* sections) and the schema (treeringc.frontend.schema) share.
Import them from treeringc.frontend.spec, which re-exports them beside load_spec.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import sympy

from ..errors import Location
from ..laws.distributions import Law
from ..laws.gaussian import JointLaw
from .expr import Parameter
from .yamltree import Scalar

FORMAT_VERSION = 1
TOP_LEVEL_KEYS = ("treeringc", "name", "description", "constants", "parameters", "inputs", "time", "wiener",
                  "states", "disturbances", "initial", "dependent", "moments", "outputs", "constraints", "form",
                  "central", "closure")
REQUIRED_KEYS = ("treeringc", "name", "states", "moments")
# keyword arguments of the generated constraint_moments(m, name, params=None, **args) and risk(..., method=...)
CONSTRAINT_KEYWORDS = ("m", "name", "method", "params")
DISCRETISATIONS = ("exact", "euler-maruyama")
TIME_KEYS = ("continuous", "dt", "discretise")
CLOSURE_KEYS = ("method", "order", "taylor", "substeps")
# exact: TreeRing's complete basis or a refusal; the others close central moments above the order
CLOSURE_METHODS = ("exact", "zero", "normal", "lognormal", "gamma")


@dataclass(frozen=True)
class Located:
    """A parsed expression and where its text starts."""

    expr: sympy.Expr
    location: Location
    text: str
    scalar: Optional[Scalar] = field(default=None, compare=False, repr=False)

    def at(self, offset: int) -> Location:
        """The file position of character `offset` of the text."""
        return self.scalar.at(offset) if self.scalar is not None else self.location


@dataclass(frozen=True)
class StateDef:
    """A state and its update. In a continuous-time spec `update` is the Euler-Maruyama step
    x + drift*dt + sum_k diffusion_k*W_k (W_k the Wiener increment over dt) and `drift`/`diffusion` are the SDE."""

    name: str
    update: Located
    name_location: Location
    drift: Optional[Located] = None
    diffusion: Tuple[Tuple[str, Located], ...] = ()


@dataclass(frozen=True)
class ContinuousTime:
    """`time: {continuous: true, dt: ..., discretise: ...}` and the spec's Wiener processes."""

    dt: sympy.Expr
    discretise: str                              # "exact" or "euler-maruyama"
    wiener: Tuple[Tuple[str, Location], ...]
    location: Location
    discretise_location: Optional[Location] = None   # the `discretise:` value (what an exact-step refusal points at)


@dataclass(frozen=True)
class Outputs:
    mean: Tuple[Located, ...] = ()
    covariance: Tuple[Located, ...] = ()


@dataclass(frozen=True)
class ParameterDef:
    """A run-time parameter: a name, its default value (exact) and an optional description."""

    name: str
    default: sympy.Expr
    description: str
    location: Location

    @property
    def symbol(self) -> Parameter:
        return Parameter(self.name)


@dataclass(frozen=True)
class ConstraintDef:
    """A chance constraint: violated when `violation` > 0 (a polynomial of the states and the `args`)."""

    name: str
    violation: Located          # g, normalised so that the condition reads g > 0
    condition: str              # the spec's text, e.g. "r^2 - (x - ox)^2 - (y - oy)^2 > 0"
    args: Tuple[str, ...]
    description: str
    location: Location
    # the highest moment of g the bounds read: 2 (E[g], E[g^2]) or 4 (also E[g^3], E[g^4], for the order-4 bounds)
    order: int = 2


@dataclass(frozen=True)
class ClosureDef:
    """`closure: {method: ..., order: K}` with an approximate method (exact is no ClosureDef: None)."""

    method: str                 # "zero", "normal", "lognormal" or "gamma"
    order: int                  # K >= 2: central moments up to order K are propagated
    location: Location          # the `closure:` mapping
    method_location: Location
    taylor: Optional[int] = None  # the degree of random angle increments' Taylor polynomials (None: the order)
    substeps: Optional[int] = None  # discretise: exact: RK4 substeps per step of the closed moment ODE (None: default)


@dataclass(frozen=True)
class SpecSource:
    """Where a spec came from: only the base name and hash ever reach generated files."""

    display_name: str
    sha256: str


@dataclass(frozen=True)
class Spec:
    name: str
    description: str
    constants: Tuple[Tuple[str, sympy.Expr], ...]
    inputs: Tuple[str, ...]
    states: Tuple[StateDef, ...]
    disturbances: Tuple[Tuple[str, Law], ...]
    initial: Tuple[Tuple[str, Law], ...]
    dependent: Tuple[Tuple[str, ...], ...]
    moments: Tuple[Located, ...]
    outputs: Outputs
    form: str
    source: SpecSource
    location: Location
    warnings: Tuple[str, ...] = field(default=())
    constraints: Tuple[ConstraintDef, ...] = field(default=())
    parameters: Tuple[ParameterDef, ...] = field(default=())
    time: Optional[ContinuousTime] = None       # None: a discrete-time spec
    # means and central moments (treeringc/algebra/central.py): True, False (raw moments E[x^a...]) or None, not
    # said: central wherever the composition allows it (the pipeline's choose_coordinates decides)
    central: Optional[bool] = None
    inputs_location: Optional[Location] = None    # the `inputs:` key (verify without --inputs points there)
    closure: Optional[ClosureDef] = None          # an approximate closure; None: exact (the default)

    @property
    def parameter_names(self) -> Tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def defaults(self) -> Dict[sympy.Symbol, sympy.Expr]:
        """Each parameter symbol mapped to its default value (substituting it gives the folded spec)."""
        return {p.symbol: p.default for p in self.parameters}
    # joint initial laws of groups of states (mvnormal, mixture); their states have no entry in `initial`
    initial_groups: Tuple[JointLaw, ...] = field(default=())

    def initial_law_of(self, name: str):
        """The state's own Law, the JointLaw of its group, or None."""
        for group in self.initial_groups:
            if name in group.states:
                return group
        return dict(self.initial).get(name)

    @property
    def state_names(self) -> Tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def notes(self) -> Tuple[str, ...]:
        """What `compile` says after a successful run: states without an initial law can start only from a
        point given at run time."""
        lacking = [state for state in self.states if self.initial_law_of(state.name) is None]
        if not lacking:
            return ()
        names = ", ".join(state.name for state in lacking)
        call = ", ".join(f"{state.name}=..." for state in lacking[:3]) + (", ..." if len(lacking) > 3 else "")
        return (f"{lacking[0].name_location}: note: no initial law for {names}: the generated code starts only "
                f"from points (initial_moments({call})); give laws under `initial:` to start from distributions",)

    @property
    def disturbance_names(self) -> Tuple[str, ...]:
        return tuple(name for name, _ in self.disturbances)

    def symbol(self, name: str) -> sympy.Symbol:
        return sympy.Symbol(name, real=True)
