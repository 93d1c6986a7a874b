"""The IR of a continuous-time spec: the run-time exponential and the notes that say what one step is.

Takes the moment ODE's terms over the IR's atoms (for `discretise: exact` with inputs or parameters inside A)
and the spec's time section; gives `RuntimeExponential` (A(u, p)'s rows, b(u, p)'s rows and a bound of
||A(u, p)||_inf) and the step's notes for docstrings and header comments (`time_notes`; `integrated_notes` for
the RK4 step of a closed moment ODE).
"""
from __future__ import annotations

from typing import Dict, Tuple

from .types import InputAtom, RuntimeExponential, Term


class UnboundedMatrix(ValueError):
    """A run-time coefficient other than an input, cos/sin of inputs or a parameter inside A(u)."""

    def __init__(self, text: str):
        self.text = text
        super().__init__(text)


def runtime_exponential(rhs: Tuple[Tuple[Term, ...], ...], input_atoms: Tuple[InputAtom, ...],
                        n_inputs: int) -> RuntimeExponential:
    """The run-time step of dm/dt = A(u, p) m + b(u, p) (float terms `rhs`): A's rows, b's rows, and the bound
    ||A||_inf <= sum_(nu, pi) |u|^nu |a|^pi max_k (sum of |coefficient| of row k's terms whose atoms bound to
    |u|^nu |a|^pi), which holds by the triangle inequality with |cos|, |sin| <= 1 (a: the prepared atoms, the
    coefficients that depend on the parameters, each bounded by its own absolute value)."""
    by_power: Dict[Tuple[Tuple[int, ...], Tuple[Tuple[int, int], ...]], Dict[int, float]] = {}
    for k, terms in enumerate(rhs):
        for term in terms:
            if not term.factors:
                continue
            unbounded = [atom.text for atom, p in zip(input_atoms, term.input_powers)
                         if p and atom.kind not in ("input", "cos", "sin", "prepared")]
            if unbounded:
                # tan(u), sqrt(u): no bound of ||A(u)|| from |u|, so the substep count could not be chosen
                raise UnboundedMatrix(unbounded[0])
            powers = [0] * n_inputs
            for atom, p in zip(input_atoms, term.input_powers):
                if p and atom.kind == "input":
                    powers[atom.phase[0][0]] += p
            prepared = tuple((j, p) for j, (atom, p) in enumerate(zip(input_atoms, term.input_powers))
                             if p and atom.kind == "prepared")
            rows = by_power.setdefault((tuple(powers), prepared), {})
            rows[k] = rows.get(k, 0.0) + abs(term.coefficient)
    bound = tuple((powers, prepared, max(rows.values())) for (powers, prepared), rows in sorted(by_power.items()))
    linear = tuple(tuple(t for t in terms if t.factors) for terms in rhs)
    forcing = tuple(tuple(t for t in terms if not t.factors) for terms in rhs)
    return RuntimeExponential(linear, forcing, bound, stage=_stage(linear, input_atoms),
                              forcing_stage=_stage(forcing, input_atoms))


def _stage(rows: Tuple[Tuple[Term, ...], ...], input_atoms: Tuple[InputAtom, ...]) -> str:
    """"prepare" when the terms `rows` read prepared atoms alone (known once per call), else "step"."""
    read = {j for terms in rows for term in terms for j, p in enumerate(term.input_powers) if p}
    return "prepare" if all(input_atoms[j].stage == "prepare" for j in read) else "step"


def time_notes(spec, discretise: str, runtime: bool = False, central: bool = False,
               parametric: bool = False, prepared: bool = False) -> Tuple[str, ...]:
    """What `step` computes for a continuous-time spec (for docstrings and header comments); `parametric`: the
    moment ODE reads run-time parameters (then a run-time exponential is A(u, p)'s); `prepared`: A reads them
    alone (RuntimeExponential.stage "prepare"), so its exponential is taken once per call."""
    dt = repr(float(spec.time.dt))
    if discretise == "exact" and runtime and prepared:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A(p) m + b(u, p) over one step with the inputs held constant. A depends on the "
                "run-time parameters p alone, so its exponential is the same at every step of a call and is taken "
                "once, when the parameters are prepared: s = max(1, ceil(dt ||A||)) substeps (||A|| bounded from "
                "the absolute values of the coefficients computed from the parameters), each a Taylor sum of 18 "
                "terms of the augmented operator, whose truncation leaves at most 2.2e-17 of the substep's "
                "increment, taken as a matrix and raised to the power s by squaring; a step is then Phi m + G c, "
                "the flow Phi = exp(A dt) and the gain G of the forcing values c = b(u, p). Rounding adds about s "
                "units in the last place. Parameters that would need more than 2^20 substeps are refused when they "
                "are prepared (a ValueError naming the parameter; in C and C++ the error code of prepare).",)
    if discretise == "exact" and central:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}, in central coordinates: "
                "`step` is the flow of the raw moment ODE dm/dt = A m + b(u) over one step with the inputs held "
                "constant (the matrix exponential taken at compile time to about 70 digits), composed with the "
                "conversions to and from the central state and expanded at compile time into one polynomial "
                "map of the means and central moments, whose terms carrying the large offsets cancel there.",)
    if discretise == "exact" and runtime and parametric:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A(u, p) m + b(u, p) over one step with the inputs held constant. A depends on "
                "the run-time parameters p (and on the inputs, where they enter it), so the exponential is applied "
                "at run time: s = max(1, ceil(dt ||A||)) substeps (||A|| bounded from |u| and the absolute values "
                "of the coefficients computed from the parameters), each a Taylor sum of 18 terms of the augmented "
                "operator, whose truncation leaves at most 2.2e-17 of the substep's increment; rounding adds about "
                "s units in the last place. Parameters that alone would need more than 2^20 substeps are refused "
                "when they are prepared (a ValueError naming the parameter; in C and C++ the error code of "
                "prepare); an input that would need more, or is not finite, gives NaN.",)
    if discretise == "exact" and runtime:
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A(u) m + b(u) over one step with the inputs held constant. A depends on the "
                "inputs, so the exponential is applied at run time: s = max(1, ceil(dt ||A(u)||)) substeps "
                "(||A(u)|| bounded from |u|), each a Taylor sum of 18 terms of the augmented operator, whose "
                "truncation leaves at most 2.2e-17 of the substep's increment; rounding adds about s "
                "units in the last place. An input that would need more than 2^20 substeps, or is not finite, "
                "gives NaN.",)
    if discretise == "exact":
        return (f"Continuous-time model (Ito SDE), discretised exactly over dt = {dt}: `step` is the flow of the "
                "moment ODE dm/dt = A m + b(u) over one step with the inputs held constant, the matrix exponential "
                "taken at compile time to about 70 digits and rounded once to double.",)
    return (f"Continuous-time model (Ito SDE), discretised by Euler-Maruyama with dt = {dt}: `step` is exact for "
            "the discrete system x + f dt + g dW (dW ~ normal(0, dt)), which is an APPROXIMATION of the SDE whose "
            "moments are off by O(dt); use `discretise: exact` for the SDE's own moments.",)


def integrated_notes(spec, integrator) -> Tuple[str, ...]:
    """What `step` computes when it integrates the closed moment ODE (an approximate closure, discretise: exact)."""
    return (f"Continuous-time model (Ito SDE), with an APPROXIMATE closure: `step` integrates the closed central "
            f"moment ODE dm/dt = F(m, u) (the generator applied to the basis, the central moments above the "
            f"closure's order replaced by the closure) over dt = {float(spec.time.dt)!r} with the inputs held "
            f"constant, by {integrator.description}: the closure's error, plus RK4's O(h^4) (far below it at "
            "the default substeps).",)
