"""The catalogue of broken specs: one entry per user error the loader must report precisely.

Each spec text marks the offending character with '§' (removed before loading): the error must point at
that line and column. `schema` says what the JSON Schema (treeringc/frontend/schema.py) does with the same spec:
"rejects" (it must reject it too), "unparsed" (the YAML layer refuses the file, so there is no data to
validate) or a reason why the schema cannot see the problem (it must then accept the data, so that this
table stays true when the schema changes).

The table drives tests/test_error_catalog.py, tests/test_schema.py and docs/errors.md; regenerate the
document with `PYTHONPATH=. python tests/error_catalog.py` (a test fails while it is stale).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Tuple

MARK = "§"
FILENAME = "spec.yaml"
REJECTS = "rejects"
UNPARSED = "unparsed"

BASE = {
    "head": "treeringc: 1\nname: demo\n",
    "states": "states:\n  x: x + w\n",
    "disturbances": "disturbances:\n  w: {dist: normal, std: 1}\n",
    "moments": "moments: [x]\n",
    "extra": "",
}


def spec(**parts: str) -> str:
    merged = dict(BASE, **parts)
    return "".join(merged[k] for k in ("head", "states", "disturbances", "moments", "extra"))


def law(text: str) -> str:
    return spec(disturbances=f"disturbances:\n  w: {text}\n")


def update(text: str) -> str:
    return spec(states=f"states:\n  x: {text}\n")


def extra_state(line: str) -> str:
    return spec(states=f"states:\n  x: x + w\n  {line}\n")


SDE_TIME = "time: {continuous: true, dt: 0.1, discretise: exact}\n"


def sde(time: str = SDE_TIME, wiener: str = "wiener: [W]\n",
        states: str = "states:\n  x: {drift: -x, diffusion: {W: 0.5}}\n", extra: str = "") -> str:
    """A continuous-time spec (an Ornstein-Uhlenbeck process) with one part replaced."""
    return "treeringc: 1\nname: demo\n" + time + wiener + states + "moments: [x]\n" + extra


@dataclass(frozen=True)
class Case:
    id: str
    group: str
    what: str
    text: str                       # with one MARK at the expected error location
    message: str                    # must appear in the first line of the error
    schema: str                     # REJECTS, UNPARSED, or why the schema cannot see it
    note: Optional[str] = None      # must appear in the note line
    raw: Tuple[Tuple[str, bytes], ...] = ()   # placeholders replaced by raw bytes after encoding
    limits: dict = field(default_factory=dict)
    compiled: bool = False          # found after loading, by the compiler (lifting, TreeRing, folding)
    language: Optional[str] = None  # found by this target's printer (`--lang`): what it cannot express

    @property
    def data(self) -> bytes:
        data = self.text.replace(MARK, "").encode("utf-8")
        for placeholder, raw in self.raw:
            data = data.replace(placeholder.encode(), raw)
        return data

    @property
    def expected_location(self) -> Tuple[int, int]:
        before = self.text[: self.text.index(MARK)]
        return before.count("\n") + 1, len(before) - (before.rfind("\n") + 1) + 1


_PARAMS = "treeringc: 1\nname: demo\nparameters: {n: 2}\n"
_DEEP = "[" * 15 + MARK + "[" * 5 + "]" * 20
_BIG = spec().replace("treeringc", MARK + "treeringc", 1) + "# padding\n" * (1 << 17)
_LONG = "x" + " + x" * 2500 + " + w"
_PARENS = "(" * 64 + MARK + "(" * 6 + "x" + ")" * 70 + " + w"

CASES = (
    # --- YAML -------------------------------------------------------------------------------------------
    Case("yaml-python-tag", "YAML", "a !!python tag (PyYAML's unsafe loaders would run it)",
         law(MARK + "!!python/object/apply:os.system ['touch marker']"),
         "YAML tag '!!python/object/apply:os.system' is not allowed", UNPARSED, "remove the tag"),
    Case("yaml-custom-tag", "YAML", "any other tag", update(MARK + "!expr x + w"),
         "YAML tag '!expr' is not allowed", UNPARSED),
    Case("yaml-standard-tag", "YAML", "even a standard tag", update(MARK + "!!float 1"),
         "YAML tag '!!float' is not allowed", UNPARSED),
    Case("yaml-duplicate-key", "YAML", "a duplicate key (YAML keeps the last one silently)",
         spec(states="states:\n  x: x + w\n  " + MARK + "x: 2*x\n"),
         "duplicate key 'x'", UNPARSED, "first given at line 4, column 3"),
    Case("yaml-anchor", "YAML", "an anchor (aliases make billion-laughs bombs)",
         law(MARK + "&law {dist: normal, std: 1}"), "YAML anchors are not allowed", UNPARSED),
    Case("yaml-alias", "YAML", "an alias", spec(moments="moments: [" + MARK + "*m]\n"),
         "YAML aliases are not allowed", UNPARSED),
    Case("yaml-tab", "YAML", "a tab in the indentation", spec(states="states:\n" + MARK + "\tx: x + w\n"),
         "tab character", UNPARSED, "spaces, not tabs"),
    Case("yaml-unterminated-quote", "YAML", "an unterminated quoted string",
         spec(head="treeringc: 1\nname: " + MARK + "'demo\n"), "unterminated quoted string", UNPARSED,
         "closing quote is missing"),
    Case("yaml-syntax", "YAML", "a YAML syntax error", update("x" + MARK + ": w"),
         "YAML syntax: mapping values are not allowed here", UNPARSED),
    Case("yaml-non-utf8", "YAML", "bytes that are not UTF-8",
         spec(head="treeringc: 1\nname: de" + MARK + "<FF>mo\n"), "not valid UTF-8", UNPARSED,
         raw=(("<FF>", b"\xff"),)),
    Case("yaml-control-character", "YAML", "a control character (here NUL)",
         spec(head="treeringc: 1\nname: de" + MARK + "<NUL>mo\n"), "character U+0000 is not allowed", UNPARSED,
         raw=(("<NUL>", b"\x00"),)),
    Case("yaml-several-documents", "YAML", "several YAML documents",
         spec(extra=MARK + "---\nname: other\n"), "exactly one YAML document", UNPARSED),
    Case("yaml-too-large", "YAML", "a file over 1 MiB", _BIG, "larger than the limit of 1048576 bytes",
         UNPARSED),
    Case("yaml-too-deep", "YAML", "nesting deeper than any spec needs (PyYAML recurses)",
         spec(moments="moments: " + _DEEP + "\n"), "YAML nests deeper than 16 levels", UNPARSED),
    Case("yaml-empty", "YAML", "an empty file", MARK + "# nothing here\n", "spec is empty", UNPARSED),
    Case("yaml-complex-key", "YAML", "a key that is not a scalar",
         spec(states="states:\n  ? " + MARK + "[x]\n  : x + w\n"), "mapping keys must be plain names", UNPARSED),

    # --- numbers --------------------------------------------------------------------------------------
    Case("number-octal", "Numbers", "a leading zero (YAML 1.1 reads 010 as 8)", law("{dist: normal, std: " + MARK + "010}"),
         "may not start with 0", "YAML 1.2 (what editors use) reads 010 as the integer 10", "write 10"),
    Case("number-fullwidth", "Numbers", "fullwidth digits (Python's int() reads ０１０ as 10)",
         law("{dist: normal, std: " + MARK + "０１０}"), "is not an ASCII digit", REJECTS),
    Case("number-arabic-indic", "Numbers", "Arabic-Indic digits", update("x + " + MARK + "٣*w"),
         "'٣' (U+0663) is not an ASCII digit", REJECTS),
    Case("number-hex", "Numbers", "a hexadecimal literal", law("{dist: normal, std: 0" + MARK + "x10}"),
         "unexpected 'x10'", "YAML 1.2 reads 0x10 as the integer 16"),
    Case("number-separator", "Numbers", "digit separators (YAML 1.1 reads 1_000 as 1000)",
         law("{dist: normal, std: " + MARK + "1_000}"), "digit separators are not allowed", REJECTS, "write 1000"),
    Case("number-sexagesimal", "Numbers", "a sexagesimal number (YAML 1.1 reads 1:30 as 90)",
         law("{dist: normal, std: 1" + MARK + ":30}"), "':' is not allowed in expressions", REJECTS),
    Case("number-nan", "Numbers", ".nan", law("{dist: normal, std: " + MARK + ".nan}"),
         "NaN and infinity are not allowed", REJECTS),
    Case("number-inf", "Numbers", ".inf", law("{dist: normal, std: " + MARK + ".inf}"),
         "NaN and infinity are not allowed", REJECTS),
    Case("number-negative-inf", "Numbers", "-.inf", law("{dist: normal, mean: -" + MARK + ".inf, std: 1}"),
         "NaN and infinity are not allowed", REJECTS),
    Case("number-overflow", "Numbers", "a literal above the double range", law("{dist: normal, std: " + MARK + "1e400}"),
         "outside the range of a double", REJECTS),
    Case("number-underflow", "Numbers", "a literal below the double range", update(MARK + "1e-400*x + w"),
         "outside the range of a double", "inside an expression string"),
    Case("number-too-many-digits", "Numbers", "a literal with thousands of digits",
         update(MARK + "9" * 5000 + "*x + w"), "more than 400 significant digits", "inside an expression string"),
    Case("number-constant-bits", "Numbers", "constants that square each other (exact rationals of 2^k bits)",
         spec(extra="constants:\n  c0: 1.0000001\n" + "".join(f"  c{i}: c{i - 1}*c{i - 1}\n" for i in range(1, 11))
              + "  c11: c10" + MARK + "*c10\n"),
         "the exact number would need more than 65536 bits", "the schema does not evaluate expressions",
         "round a constant to a decimal literal"),
    Case("number-constant-nesting", "Numbers", "constants nested in constants without bound",
         spec(extra="constants:\n  c0: 1\n" + "".join(f"  c{i}: cos(c{i - 1})\n" for i in range(1, 64))
              + "  c64: " + MARK + "cos(c63)\n"),
         "constant 'c64' is an exact expression of more than 64 levels of nesting",
         "the schema does not evaluate expressions"),
    Case("number-undecidable-division", "Numbers", "division by a number that is exactly 0 but not visibly so",
         update("x/" + MARK + "(cos(1)^2 + sin(1)^2 - 1) + w"), "division by zero",
         "the schema does not evaluate expressions"),
    Case("number-not-a-number", "Numbers", "a parameter that is not a number", law("{dist: normal, std: " + MARK + "abc}"),
         "undeclared name 'abc' in parameter 'std'", "names are allowed (constants)",
         "numbers, pi, the declared constants and parameters"),
    Case("law-input-not-location-scale", "Numbers", "a gamma scale that reads an input",
         spec(head="treeringc: 1\nname: demo\ninputs: [v]\n",
              disturbances="disturbances:\n  w: {dist: gamma, shape: 2, scale: " + MARK + "v}\n"),
         "gamma parameter 'scale' of disturbance 'w' reads an input", "names are allowed (constants)",
         "only the keys of normal, laplace, uniform and point laws may read inputs"),
    Case("number-state-in-parameter", "Numbers", "a state in a numeric field", law("{dist: normal, std: " + MARK + "x}"),
         "'x' is a state, but parameter 'std' may only use numbers, pi, the declared constants and parameters",
         "names are allowed (constants)"),

    # --- structure ------------------------------------------------------------------------------------
    Case("key-unknown", "Structure", "an unknown key", spec(extra=MARK + "moment: [x]\n"),
         "unknown key 'moment' in the spec", REJECTS, "did you mean 'moments'?"),
    Case("key-unknown-parameter", "Structure", "an unknown law parameter",
         law("{dist: normal, std: 1, " + MARK + "sd: 2}"), "unknown key 'sd' in a normal law", REJECTS,
         "did you mean 'std'?"),
    Case("key-missing", "Structure", "a missing required key", spec(moments="").replace("treeringc", MARK + "treeringc", 1),
         "the spec is missing the required key 'moments'", REJECTS),
    Case("key-missing-parameter", "Structure", "a missing law parameter", law(MARK + "{dist: uniform, low: 0}"),
         "uniform law of disturbance 'w' is missing 'high'", REJECTS),
    Case("key-boolean-state", "Structure", "a state named 'on' (YAML 1.1 reads it as true)",
         spec(states="states:\n  " + MARK + "on: on + w\n"), "read by YAML as a boolean or null",
         "YAML 1.2 reads on as a string", 'quote it: "on"'),
    Case("key-null-state", "Structure", "a state named 'null'", spec(states="states:\n  " + MARK + "null: 1\n"),
         "read by YAML as a boolean or null", "the key is the string 'null' to a language server", 'quote it'),
    Case("key-boolean-input", "Structure", "an input named 'no'",
         spec(extra="inputs: [" + MARK + "no]\n"), "read by YAML as a boolean or null",
         "YAML 1.2 reads no as a string", 'quote it: "no"'),
    Case("type-states", "Structure", "states given as a list", spec(states="states: " + MARK + "[x]\n"),
         "states must be a mapping, not a list", REJECTS),
    Case("type-moments", "Structure", "moments given as a scalar", spec(moments="moments: " + MARK + "x\n"),
         "moments must be a list, not a scalar", REJECTS),
    Case("type-parameter", "Structure", "a list where a number belongs", law("{dist: normal, std: " + MARK + "[1]}"),
         "parameter 'std' must be a single value, not a list", REJECTS),
    Case("empty-states", "Structure", "no states", spec(states="states: " + MARK + "{}\n"),
         "states must declare at least one state", REJECTS),
    Case("empty-moments", "Structure", "no moments", spec(moments="moments: " + MARK + "[]\n"),
         "moments must list at least one moment", REJECTS),
    Case("moment-group-empty", "Structure", "a moment group of no variables",
         spec(moments="moments: [{order: 2, of: " + MARK + "[]}]\n"), "must list at least one variable in 'of'",
         REJECTS),
    Case("moment-unknown-state", "Structure", "a moment of an unknown state", spec(moments="moments: [" + MARK + "y]\n"),
         "undeclared name 'y' in a moment", "the schema does not cross-reference names", "states: x"),
    Case("moment-of-disturbance", "Structure", "a moment of a disturbance", spec(moments="moments: [x*" + MARK + "w]\n"),
         "'w' is a disturbance, but a moment may only use states", "the schema does not cross-reference names"),
    Case("initial-unknown-state", "Structure", "an initial law for an unknown name",
         spec(extra="initial:\n  " + MARK + "z: 0\n"), "initial law for 'z', which is not a state",
         "the schema does not cross-reference names", "states: x"),
    Case("declared-twice", "Structure", "a name declared twice", spec(disturbances="disturbances:\n  " + MARK + "x: 1\n"),
         "'x' is already declared as state", "the schema does not cross-reference names", "first declared at line 4"),
    Case("moment-group-too-large", "Structure", "a moment group of astronomically many moments",
         spec(states="states:\n  x: x + w\n" + "".join(f"  x{i}: x{i}\n" for i in range(2, 31)),
              moments="moments: [" + MARK + "{order: 64, of: [" + ", ".join(["x"] + [f"x{i}" for i in range(2, 31)])
              + "]}]\n"), "moment group asks for", "the schema does not count combinations"),
    Case("format-version", "Structure", "an unknown format version",
         spec(head="treeringc: " + MARK + "2\nname: demo\n"), "unsupported spec format version '2'", REJECTS),
    Case("form-unknown", "Structure", "an unknown form", spec(extra="form: " + MARK + "full\n"),
         "unknown form 'full'", REJECTS, "forms: reduced, unreduced"),
    Case("central-not-boolean", "Structure", "`central` that is not true or false",
         spec(extra="central: " + MARK + "yes\n"), "central must be true or false, not 'yes'", REJECTS,
         "central: true propagates means and central moments"),
    Case("closure-order-below-2", "Structure", "an approximate closure of order below 2",
         spec(extra="closure: {method: normal, order: " + MARK + "1}\n"), "closure order 1 is below 2", REJECTS,
         "keeps at least the covariance"),
    Case("closure-unknown-method", "Structure", "an unknown closure method",
         spec(extra="closure: {method: " + MARK + "gaussian, order: 2}\n"), "unknown closure method 'gaussian'",
         REJECTS, "methods: exact, zero, normal, lognormal, gamma"),
    Case("closure-taylor-zero", "Structure", "a Taylor degree below 1",
         spec(extra="closure: {method: normal, order: 2, taylor: " + MARK + "0}\n"), "Taylor degree 0 is below 1",
         REJECTS, "taylor: N >= 1"),
    Case("closure-no-order", "Structure", "an approximate closure without an order",
         spec(extra="closure: " + MARK + "{method: zero}\n"), "closure method 'zero' needs an order",
         "the schema does not tie the order to the method (exact needs none)", "add `order: K` (K >= 2"),

    # --- joint initial laws ------------------------------------------------------------------------
    Case("joint-not-a-state", "Joint initial laws", "a joint law over a name that is not a state",
         spec(extra="initial:\n  pose: {dist: mvnormal, of: [x, " + MARK + "q], mean: [0, 0], cov: [[1, 0], [0, 1]]}\n"),
         "'q' in the joint law 'pose' is not a state", "the schema does not cross-reference names", "states: x"),
    Case("joint-keyed-by-state", "Joint initial laws", "a joint law keyed by a state instead of a group name",
         spec(extra="initial:\n  " + MARK + "x: {dist: mvnormal, of: [x], mean: [0], cov: [[1]]}\n"),
         "a joint law is keyed by a group name, and 'x' is a state", "the schema does not cross-reference names"),
    Case("joint-state-twice", "Joint initial laws", "a state with its own law and a joint one",
         spec(extra="initial:\n  x: 0\n  pose: {dist: mvnormal, of: [" + MARK + "x], mean: [0], cov: [[1]]}\n"),
         "state 'x' already has an initial law", "the schema does not cross-reference names", "given at line 9"),
    Case("joint-mean-length", "Joint initial laws", "a mean of the wrong length",
         spec(states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: " + MARK + "[0], cov: [[1, 0], [0, 1]]}\n"),
         "mean has 1 entries for 2 states", "the schema does not compare lengths"),
    Case("joint-cov-shape", "Joint initial laws", "a covariance row of the wrong length",
         spec(states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: [0, 0], cov: [[1, 0], " + MARK + "[0]]}\n"),
         "a row of cov has 1 entries for 2 states", "the schema does not compare lengths"),
    Case("joint-cov-asymmetric", "Joint initial laws", "a covariance that is not symmetric",
         spec(states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: [0, 0], cov: [[1, 0.5], [" + MARK
                    + "0.4, 1]]}\n"),
         "cov is not symmetric: entry (2, 1) is 2/5 but entry (1, 2) is 1/2", "the schema does not do linear algebra"),
    Case("joint-cov-indefinite", "Joint initial laws", "a covariance with a negative eigenvalue",
         spec(states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: [0, 0], cov: " + MARK
                    + "[[1, 1.0000000001], [1.0000000001, 1]]}\n"),
         "cov is not positive semi-definite (its smallest eigenvalue is -1e-10)",
         "the schema does not do linear algebra", "a covariance matrix has no negative eigenvalues"),
    Case("mixture-weight-sum", "Joint initial laws", "mixture weights that do not sum to 1",
         spec(extra="initial:\n  pose:\n    dist: mixture\n    of: [x]\n    components:\n      " + MARK
                    + "- {weight: 0.5, mean: [0], cov: [[1]]}\n      - {weight: 0.25, mean: [1], cov: [[1]]}\n"),
         "mixture weights sum to 0.75, not 1", "the schema does not add numbers"),
    Case("mixture-weight-negative", "Joint initial laws", "a mixture weight that is not positive",
         spec(extra="initial:\n  pose:\n    dist: mixture\n    of: [x]\n    components:\n"
                    "      - {weight: " + MARK + "-0.5, mean: [0], cov: [[1]]}\n      - {weight: 1.5, mean: [1], cov: [[1]]}\n"),
         "mixture weights must be positive, not -1/2", REJECTS),
    Case("joint-parametric", "Joint initial laws", "a parameter in a mixture (an mvnormal may have them)",
         spec(head="treeringc: 1\nname: demo\nparameters: {s: 1}\n",
              extra="initial:\n  pose: {dist: mixture, of: [x], components: [{weight: 1, mean: [0], cov: [["
                    + MARK + "s]]}]}\n"),
         "an entry of cov of a mixture initial law depends on a parameter", "the schema does not cross-reference names",
         "an mvnormal's mean and cov may hold parameters"),
    Case("joint-parametric-indefinite", "Joint initial laws", "a parametric covariance indefinite at the defaults",
         spec(head="treeringc: 1\nname: demo\nparameters: {s: 1, r: 2}\n", states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: [0, 0], cov: " + MARK
                    + "[[s, r], [r, s]]}\n"),
         "cov is not positive semi-definite at the parameters' defaults (its smallest eigenvalue is -1)",
         "the schema does not do linear algebra"),
    Case("joint-parametric-asymmetric", "Joint initial laws", "a parametric covariance that is not symmetric",
         spec(head="treeringc: 1\nname: demo\nparameters: {r: 0.1}\n", states="states:\n  x: x + w\n  y: y\n",
              extra="initial:\n  pose: {dist: mvnormal, of: [x, y], mean: [0, 0], cov: [[1, r], [" + MARK
                    + "2*r, 1]]}\n"),
         "cov is not symmetric: entry (2, 1) is 2*r but entry (1, 2) is r", "the schema does not do linear algebra"),
    Case("joint-unknown-key", "Joint initial laws", "an unknown key in an mvnormal law",
         spec(extra="initial:\n  pose: {dist: mvnormal, of: [x], mean: [0], " + MARK + "var: [[1]]}\n"),
         "unknown key 'var' in an mvnormal law", REJECTS),

    # --- expressions ----------------------------------------------------------------------------------
    Case("expr-call", "Expressions", "a call other than cos/sin", update("x + " + MARK + "floor(x)"),
         "call of 'floor' is not allowed", "names and parentheses are valid tokens"),
    Case("expr-runtime-function", "Expressions", "a function of run-time coefficients on a disturbance",
         update("x + " + MARK + "exp(w)"), "exp(w) depends on 'w', which is random: exp applies only to run-time "
         "coefficients", "names and parentheses are valid tokens"),
    Case("expr-smooth-state", "Expressions", "a smooth function of a random state without an approximate closure",
         update("x + " + MARK + "tan(x) + w"), "tan(x) depends on 'x', which is random: tan applies only to run-time "
         "coefficients", "names and parentheses are valid tokens", "opt in to an approximate closure"),
    Case("expr-import", "Expressions", "__import__('os').system(...)",
         update(MARK + "__import__('os').system('touch marker')"), "call of '__import__' is not allowed", REJECTS),
    Case("expr-open", "Expressions", "open(...)", update(MARK + "open('marker', 'w')"),
         "call of 'open' is not allowed", REJECTS),
    Case("expr-attribute", "Expressions", "an attribute", update("x" + MARK + ".real + w"),
         "attribute access is not allowed", REJECTS),
    Case("expr-dunder", "Expressions", "a dunder attribute", update("x" + MARK + ".__class__.__bases__ + w"),
         "attribute access is not allowed", REJECTS),
    Case("expr-subscript", "Expressions", "a subscript", update("x" + MARK + "[0] + w"),
         "subscripts and lists are not allowed", REJECTS),
    Case("expr-lambda", "Expressions", "a lambda", update("'(" + MARK + "lambda: x)() + w'"),
         "Python keyword 'lambda' is not allowed", REJECTS),
    Case("expr-comprehension", "Expressions", "a comprehension", update("'" + MARK + "[x for x in w]'"),
         "subscripts and lists are not allowed", REJECTS),
    Case("expr-fstring", "Expressions", "an f-string", update(MARK + "f'{x}' + w"),
         "prefixed strings such as f'...' are not allowed in expressions", REJECTS),
    Case("expr-undeclared", "Expressions", "an undeclared name", update("x + " + MARK + "z + w"),
         "undeclared name 'z' in update of state 'x'", "the schema does not cross-reference names",
         "declared names: w, x"),
    Case("expr-multiline-plain", "Expressions", "an error in a plain expression continued over lines",
         update("x +\n    w +\n    " + MARK + "z"), "undeclared name 'z'", "the schema does not cross-reference names"),
    Case("expr-multiline-literal", "Expressions", "an error in a literal block (|)",
         update("|\n    x + w\n      + " + MARK + "z"), "undeclared name 'z'", "the schema does not cross-reference names"),
    Case("expr-multiline-folded", "Expressions", "an error in a folded block (>)",
         update(">-\n    x + w\n    + " + MARK + "z"), "undeclared name 'z'", "the schema does not cross-reference names"),
    Case("yaml-line-separator-in-comment", "YAML", "U+2028 and U+0085 in a comment break no line (YAML 1.2)",
         spec(head="treeringc: 1\nname: demo\n# a comment \u2028 with separators \u0085 inside\n",
              states="states:\n  x: x + " + MARK + "z\n"), "undeclared name 'z'",
         "the schema does not cross-reference names"),
    Case("expr-did-you-mean", "Expressions", "a misspelt name", update("x + " + MARK + "ww"),
         "undeclared name 'ww'", "the schema does not cross-reference names", "did you mean 'w'?"),
    Case("state-prime", "Structure", "a state written x' (the key names the state, the value is its next value)",
         spec(states="states:\n  " + MARK + "x': x + w\n"), "state name 'x'' has a prime", REJECTS,
         "drop the prime"),
    Case("moment-expectation", "Structure", "a moment written E[x^2]",
         spec(moments='moments: [x, "' + MARK + 'E[x^2]"]\n'), "write the moment E[x^2] as x^2", REJECTS,
         "E[...] is implied"),
    Case("expr-escaped-double-quoted", "Expressions", "columns count the file's characters through escapes",
         update('"x + \\u0077 + ' + MARK + '\\u007a"'), "undeclared name 'z'",
         "the schema does not cross-reference names"),
    Case("expr-escaped-single-quoted", "Expressions", "columns count the file's characters through ''",
         update("'x + " + MARK + "''a'' + w'"), "strings are not allowed in expressions", REJECTS),
    Case("expr-sympy-global", "Expressions", "SymPy's E is not predefined", update("x + " + MARK + "E*w"),
         "undeclared name 'E'", "the schema does not cross-reference names"),
    Case("expr-fractional-exponent", "Expressions", "a non-integer exponent", update("x**" + MARK + "0.5 + w"),
         "exponents must be non-negative integers, not '1/2'", "exponents are inside expression strings"),
    Case("expr-huge-exponent", "Expressions", "a huge exponent", update("x*2**" + MARK + "10**10 + w"),
         "exponent 10000000000 is larger than the limit of 64", "exponents are inside expression strings",
         "raise it with --max-exponent"),
    Case("expr-nested-exponent", "Expressions", "nested powers past the limit", update("(x^8)" + MARK + "^16 + w"),
         "exponent 128 (nested powers multiply) is larger than the limit of 64",
         "exponents are inside expression strings", "--max-exponent"),
    Case("expr-constant-power", "Expressions", "a constant power outside the double range",
         update("x*(3^64)" + MARK + "^64 + w"), "the constant power is outside the range of a double",
         "exponents are inside expression strings"),
    Case("expr-nesting", "Expressions", "parentheses nested too deeply", update(_PARENS),
         "expression nests deeper than 64 levels", "the schema does not parse expressions"),
    Case("expr-length", "Expressions", "an expression over 10000 characters", update(MARK + _LONG),
         "expression is longer than 10000 characters", "the schema does not bound expression length"),
    Case("expr-nodes", "Expressions", "too many nodes (here with a limit of 50)",
         update("x" + " + x" * 24 + " + " + MARK + "w + x"), "expression has more than 50 nodes",
         "the schema does not parse expressions", limits={"max_nodes": 50}),
    Case("expr-expansion", "Expressions", "an expression whose expansion explodes",
         update(MARK + "(1 + x + w + x*w + x^2 + w^2)^64"), "would expand to more than 100000 terms",
         "the schema does not parse expressions"),
    Case("expr-syntax", "Expressions", "a syntax error", update("x + " + MARK + "* w"),
         "unexpected '*' in update of state 'x'", "the schema checks tokens, not grammar",
         "expected a number, a name or '('"),
    Case("expr-unclosed", "Expressions", "an unclosed parenthesis", update("cos(x" + MARK),
         "expected ')' to close the '(' at column 9", "the schema checks tokens, not grammar"),
    Case("expr-division", "Expressions", "division by a state", update("x / " + MARK + "w"),
         "division is only allowed by run-time coefficients (numbers, constants, parameters, inputs)",
         "the schema checks tokens, not grammar"),
    Case("expr-empty", "Expressions", "an empty expression", update("'" + MARK + "'"),
         "empty update of state 'x'", REJECTS),

    # --- distributions --------------------------------------------------------------------------------
    Case("law-std-zero", "Distributions", "std = 0", law("{dist: normal, std: " + MARK + "0}"),
         "normal parameter 'std' must be positive, not 0", REJECTS),
    Case("law-std-negative", "Distributions", "std < 0", law("{dist: normal, std: " + MARK + "-1}"),
         "normal parameter 'std' must be positive, not -1", REJECTS),
    Case("law-std-exactly-zero", "Distributions", "std that SymPy cannot decide (exactly 0), decided numerically",
         law("{dist: normal, std: " + MARK + "cos(1)^2 + sin(1)^2 - 1}"),
         "normal parameter 'std' must be positive, not -1 + cos(1)^2 + sin(1)^2 (which is 0 to 1000 digits)",
         "the schema does not evaluate expressions"),
    Case("law-low-high-undecidable", "Distributions", "uniform low = high, not visibly so",
         law("{dist: uniform, low: 1, high: " + MARK + "cos(1)^2 + sin(1)^2}"),
         "uniform law needs low < high", "the schema cannot compare two fields"),
    Case("law-alpha", "Distributions", "beta alpha <= 0", law("{dist: beta, alpha: " + MARK + "0, beta: 2}"),
         "beta parameter 'alpha' must be positive", REJECTS),
    Case("law-low-high", "Distributions", "uniform low >= high", law("{dist: uniform, low: 1, high: " + MARK + "1}"),
         "uniform law needs low < high", "the schema cannot compare two fields"),
    Case("law-probs-sum", "Distributions", "probabilities not summing to 1",
         law("{dist: discrete, values: [0, 1], probs: " + MARK + "[0.5, 0.6]}"),
         "discrete probabilities sum to 1.1, not 1", "the schema cannot sum a list"),
    Case("law-probs-negative", "Distributions", "a negative probability",
         law("{dist: discrete, values: [0, 1], probs: " + MARK + "[1.5, -0.5]}"),
         "discrete probabilities must not be negative", REJECTS),
    Case("law-probs-count", "Distributions", "values and probs of different lengths",
         law("{dist: discrete, values: [0, 1], probs: " + MARK + "[1]}"),
         "discrete law has 2 values but 1 probabilities", "the schema cannot compare two fields"),
    Case("law-unknown-family", "Distributions", "an unknown family", law("{dist: " + MARK + "normall, std: 1}"),
         "unknown distribution family 'normall'", REJECTS, "did you mean 'normal'?"),
    Case("law-no-dist", "Distributions", "a law without 'dist'", law(MARK + "{std: 1}"),
         "needs a 'dist' key", REJECTS, "families: normal, uniform"),
    Case("law-missing", "Distributions", "a disturbance without a law",
         spec(disturbances="disturbances:\n  w:" + MARK + "\n"), "disturbance 'w' has no law", REJECTS),
    Case("law-std-and-var", "Distributions", "both std and var", law(MARK + "{dist: normal, std: 1, var: 1}"),
         "needs exactly one of std or var", REJECTS),

    # --- the model (found by the compiler) --------------------------------------------------------------
    Case("closure-pendulum", "Model", "an angle driven by a polynomial state (the pendulum)",
         spec(states="states:\n  theta: theta + 0.1*" + MARK + "omega\n  omega: omega - 0.1*sin(theta) + w\n",
              moments="moments: [omega]\n"),
         "'omega' is a polynomial state inside the update of angle state 'theta'",
         "the schema cannot see the model's structure", "exact closure needs angles driven only by angles",
         compiled=True),
    Case("closure-lotka-volterra", "Model", "predator and prey (Lotka-Volterra): no finite closure, said early",
         spec(states="states:\n  x: 1.1*x - 0.02*x*y\n  y: " + MARK + "0.9*y + 0.01*x*y + w\n"),
         "the model has no finite moment closure: the update of 'y' contains x*y",
         "the schema cannot see the model's structure", "needs an approximate closure", compiled=True),
    Case("closure-square", "Model", "a state that squares itself", update(MARK + "x^2 + w"),
         "the model has no finite moment closure: the update of 'x' contains x^2",
         "the schema cannot see the model's structure", compiled=True),
    Case("range-coefficient", "Model", "a folded coefficient outside the range of a double",
         update(MARK + "1e300*1e300*x + w"), "a coefficient of the update of moment x is 1.0e+600, outside the range",
         "the schema does not evaluate expressions", "rescale the model", compiled=True),
    Case("range-disturbance-moment", "Model", "a disturbance moment outside the range of a double",
         spec(disturbances="disturbances:\n  w: " + MARK + "{dist: normal, std: 1e200}\n", moments="moments: [x^2]\n"),
         "the disturbance moment E[w^2] is 1.0e+400, outside the range of a double",
         "the schema does not evaluate moments", compiled=True),
    Case("range-initial-moment", "Model", "an initial moment outside the range of a double",
         spec(moments="moments: [x^2]\n", extra="central: false\ninitial:\n  x: " + MARK
              + "{dist: normal, mean: 1e200, std: 1}\n"),     # raw moments: central ones hold 1e200 and 1
         "the initial moment E[x^2] is 1.0e+400, outside the range of a double",
         "the schema does not evaluate moments", compiled=True),
    Case("central-angle-spread-parameter", "Model", "central coordinates with an angle's initial spread a "
         "parameter", spec(head="treeringc: 1\nname: demo\ncentral: true\nparameters: {s: 0.1}\n",
                           states="states:\n  x: x + cos(theta)\n  theta: theta + w\n",
                           extra="initial:\n  theta: " + MARK + "{dist: uniform, low: -s, high: s}\n"),
         "the uniform initial law of angle 'theta' depends on parameters in its spread",
         "the schema cannot see the model's structure", "may have a parametric spread only when it is a normal",
         compiled=True),
    Case("central-exact-inputs-in-matrix", "Model", "central coordinates with `discretise: exact` and an "
         "input that multiplies moments", sde(time="time: " + MARK + "{continuous: true, dt: 0.1, discretise: "
                                             "exact}\n", states="states:\n  x: {drift: u - x, diffusion: {W: 0.5}}\n",
                                             extra="inputs: [u]\ncentral: true\n").replace("moments: [x]",
                                                                                             "moments: [x, x^2]"),
         "central coordinates are not available with `discretise: exact` when inputs multiply moments",
         "the schema cannot see the model's structure", "discretise: euler-maruyama", compiled=True),

    Case("closure-raw-coordinates", "Model", "an approximate closure in raw coordinates",
         update("x - 0.1*x^3 + w").replace("moments: [x]", "central: false\nclosure: " + MARK
                                          + "{method: normal, order: 2}\nmoments: [x]"),
         "an approximate closure works in central coordinates", "the schema cannot see the model's structure",
         "drop `central: false`", compiled=True),
    Case("closure-lognormal-negative", "Model", "a log-normal closure of a state that can be negative",
         spec(states="states:\n  x: x - 0.1*x^3 + w\n", extra="central: true\nclosure: {method: lognormal, "
              "order: 2}\ninitial:\n  x: " + MARK + "{dist: normal, mean: 1, std: 0.1}\n"),
         "the lognormal closure needs positive states: state 'x' starts from normal(", "the schema cannot see "
         "the model's structure", "use method: normal or zero", compiled=True),
    Case("closure-gamma-negative", "Model", "a gamma closure of a state that can be negative",
         spec(states="states:\n  x: " + MARK + "x - 0.1*x^3 + w\n", extra="central: true\nclosure: {method: gamma, "
              "order: 2}\ninitial:\n  x: {dist: uniform, low: 0.5, high: 1}\n"), "the gamma closure needs positive "
         "states: the update of state 'x' reads the disturbance 'w' (normal(", "the schema cannot see the model's "
         "structure", "use method: normal or zero", compiled=True),
    Case("closure-smooth-input", "Model", "a smooth function of a state and an input under an approximate closure",
         spec(states="states:\n  x: " + MARK + "0.8*x + exp(-x*u) + w\n",
              extra="inputs: [u]\ncentral: true\nclosure: {method: normal, order: 2}\n"),
         "exp(-u*x) reads 'u' beside random states: the expansion about the running mean computes its coefficients "
         "from the moments alone", "the schema cannot see the model's structure", "multiply by run-time "
         "coefficients outside the call", compiled=True),
    Case("closure-smooth-angle", "Model", "a smooth function of an angle under an approximate closure",
         spec(states="states:\n  x: 0.8*x + cos(theta) + w\n  theta: " + MARK + "theta + 0.1*tan(theta) + w\n",
              extra="central: true\nclosure: {method: normal, order: 2}\n"),
         "tan(theta) reads the angle 'theta', which is lifted to its cos and sin", "the schema cannot see the "
         "model's structure", "write it through cos(theta) and sin(theta)", compiled=True),
    Case("closure-sde-parameter-at-zero", "Model", "a log-normal or gamma closure of an SDE whose drift at 0 "
         "reads a run-time parameter (its sign, so whether the paths stay positive, is not known at compile time)",
         sde(states="states:\n  x: {drift: " + MARK + "a*x - x^2 + b, diffusion: {W: 0.3*x}}\n",
             extra="parameters: {a: 1, b: 0.01}\ninitial:\n  x: {dist: gamma, shape: 100, scale: 0.005}\n"
                   "central: true\nclosure: {method: gamma, order: 2}\n"),
         "the gamma closure needs positive states: the drift of state 'x' at x = 0 is b, not a number >= 0",
         "the schema cannot see the model's structure", "use method: normal or zero", compiled=True),
    Case("closure-sde-boundary", "Model", "a log-normal or gamma closure of an SDE whose diffusion does not "
         "vanish at 0 (the paths can cross below 0)",
         sde(states="states:\n  x: {drift: x - x^2, diffusion: {W: " + MARK + "0.3}}\n",
             extra="initial:\n  x: {dist: gamma, shape: 100, scale: 0.005}\ncentral: true\n"
                   "closure: {method: gamma, order: 2}\n"),
         "the gamma closure needs positive states: the diffusion of state 'x' does not vanish at x = 0",
         "the schema cannot see the model's structure", "use method: normal or zero", compiled=True),
    Case("closure-substeps-zero", "Structure", "an RK4 substep count below 1",
         spec(extra="closure: {method: normal, order: 2, substeps: " + MARK + "0}\n"),
         "RK4 substep count 0 is outside 1..10000", REJECTS),
    Case("casadi-runtime-exponential", "Model", "`--lang casadi` with `discretise: exact` and an input that "
         "multiplies moments (the step is a run-time matrix exponential)",
         sde(time="time: {continuous: true, dt: 0.1, discretise: " + MARK + "exact}\n",
             states="states:\n  x: {drift: -u*x, diffusion: {W: 0.5}}\n", extra="inputs: [u]\ncentral: false\n"),
         "--lang casadi cannot express this spec's step", "the schema does not know the target",
         "or `discretise: euler-maruyama`", compiled=True, language="casadi"),

    # --- names ----------------------------------------------------------------------------------------
    Case("name-grammar", "Names", "a name of the expression grammar", extra_state(MARK + "cos: x"),
         "state name 'cos' is a function or constant of the expression grammar", REJECTS, "choose another name"),
    Case("name-keyword", "Names", "a state named like a Python keyword", extra_state(MARK + "class: x"),
         "state name 'class' is a Python keyword (initial_moments(NAME=...)", REJECTS),
    Case("name-non-ascii", "Names", "a non-ASCII name", extra_state(MARK + "é: x"),
         "state name 'é' is not an ASCII identifier", REJECTS),
    Case("name-too-long", "Names", "a name over 32 characters", extra_state(MARK + "a" * 33 + ": x"),
         "is longer than 32 characters", REJECTS),
    Case("name-double-underscore", "Names", "double underscores", extra_state(MARK + "a__b: x"),
         "reserved (leading or double underscores)", REJECTS),
    Case("name-case-collision", "Names", "two names equal but for case", extra_state(MARK + "X: x"),
         "state 'X' differs from state 'x' only in case", "the schema does not cross-reference names",
         "names must differ ignoring case"),
    Case("spec-name-upper", "Names", "a spec name with capitals", spec(head="treeringc: 1\nname: " + MARK + "Demo\n"),
         "must be a lower-case identifier", REJECTS),
    Case("spec-name-module", "Names", "a spec name that shadows a Python module",
         spec(head="treeringc: 1\nname: " + MARK + "random\n"), "is the name of a Python module", REJECTS,
         "random.py would shadow it"),
    Case("spec-name-posix-header", "Names", "a spec name that shadows a POSIX header",
         spec(head="treeringc: 1\nname: " + MARK + "unistd\n"), "is the name of a standard C or POSIX header",
         REJECTS, "unistd.h would shadow <unistd.h>"),
    Case("spec-name-macro", "Names", "a spec name that compilers predefine as a macro",
         spec(head="treeringc: 1\nname: " + MARK + "linux\n"), "is a macro that C and C++ compilers predefine",
         REJECTS, "namespace linux"),
    Case("spec-name-typedef", "Names", "a spec name that <cmath> declares (a typedef)",
         spec(head="treeringc: 1\nname: " + MARK + "double_t\n"), "is declared at global scope by <cmath>",
         REJECTS, "namespace double_t"),
    # --- constraints ----------------------------------------------------------------------------------
    Case("constraint-no-comparison", "Constraints", "a violated_if that is no comparison",
         spec(extra='constraints:\n  c: {violated_if: "' + MARK + 'x + 1"}\n'), "must be a comparison", REJECTS,
         "write the condition under which the constraint is violated"),
    Case("constraint-two-comparisons", "Constraints", "a chained comparison",
         spec(extra='constraints:\n  c: {violated_if: "x > 1 ' + MARK + '> 0"}\n'), "may compare only once", REJECTS),
    Case("constraint-or-equal", "Constraints", "'>=' instead of '>'",
         spec(extra='constraints:\n  c: {violated_if: "x ' + MARK + '>= 1"}\n'), "'>=' in violated_if", REJECTS),
    Case("constraint-arg-clash", "Constraints", "an argument named like a state",
         spec(extra='constraints:\n  c: {violated_if: "x > 1", args: [' + MARK + 'x]}\n'), "is already declared",
         "the schema does not cross-reference names", "arguments need names of their own"),
    Case("constraint-unknown-key", "Constraints", "a misspelt key",
         spec(extra='constraints:\n  c: {violated_if: "x > 1", ' + MARK + 'arg: [r]}\n'), "unknown key 'arg'", REJECTS,
         "did you mean 'args'"),
    Case("constraint-order", "Constraints", "an order other than 2 or 4",
         spec(extra='constraints:\n  c: {violated_if: "x > 1", order: ' + MARK + '3}\n'),
         "the order of constraint 'c' must be 2 or 4, not '3'", REJECTS, "order 4 adds E[g^3] and E[g^4]"),
    Case("constraint-name-case", "Constraints", "two constraint names that differ only in case",
         spec(extra='constraints:\n  disc: {violated_if: "x > 1"}\n  ' + MARK + 'Disc: {violated_if: "x > 2"}\n'),
         "constraint 'Disc' differs from constraint 'disc' only in case", "the schema does not cross-reference names",
         "the C target derives upper-case macro names from them"),
    Case("constraint-nested-trig", "Constraints", "a trigonometric call inside another",
         spec(states="states:\n  x: x + cos(th)\n  th: th + w\n",
              extra='constraints:\n  c: {violated_if: "' + MARK + 'cos(cos(th)) > 0"}\n'),
         "constraint 'c' has a nested trigonometric call cos(cos(th))", "the schema does not parse expressions",
         "an integer multiple of an angle state plus a constant or parameter offset", compiled=True),
    Case("constraint-undeclared", "Constraints", "a name neither state, constant nor argument",
         spec(extra='constraints:\n  c: {violated_if: "x > ' + MARK + 'r"}\n'), "undeclared name 'r'",
         "the schema does not parse expressions"),
    Case("spec-name-header", "Names", "a spec name that shadows a C header",
         spec(head="treeringc: 1\nname: " + MARK + "stdint\n"), "is the name of a standard C or POSIX header", REJECTS),
    Case("param-exponent", "Parameters", "a parameter as an exponent",
         spec(head=_PARAMS, states="states:\n  x: x^" + MARK + "n + w\n"),
         "exponents must be non-negative integers, not 'n'", "exponents are inside expression strings",
         "a parameter is a run-time value and cannot be an exponent"),
    Case("param-default-invalid", "Parameters", "a default that makes a law invalid",
         spec(head=_PARAMS, disturbances="disturbances:\n  w: {dist: normal, std: " + MARK + "-n}\n"),
         "normal parameter 'std' must be positive, not -2 (the default of '-n')",
         "the schema cannot evaluate expressions"),
    Case("param-default-not-number", "Parameters", "a default that is not a number",
         spec(head="treeringc: 1\nname: demo\nparameters: {n: " + MARK + "x}\n"),
         "undeclared name 'x' in the default of parameter 'n'", "the schema does not cross-reference names"),

    # --- continuous time --------------------------------------------------------------------------------
    Case("sde-disturbances", "Continuous time", "disturbances in a continuous-time spec",
         sde(extra=MARK + "disturbances:\n  w: {dist: normal, std: 1}\n"),
         "a continuous-time spec has no disturbances", REJECTS, "list them under `wiener:`"),
    Case("sde-state-expression", "Continuous time", "a state given as an update in a continuous-time spec",
         sde(states="states:\n  x: " + MARK + "x + 1\n"), "must be a mapping, not a scalar", REJECTS,
         "{drift: EXPR, diffusion: {W: EXPR}}"),
    Case("sde-drift-in-discrete", "Continuous time", "a drift in a discrete-time spec",
         spec(states="states:\n  x: " + MARK + "{drift: -x}\n", disturbances=""),
         "needs a continuous-time spec", REJECTS, "time: {continuous: true"),
    Case("sde-wiener-without-time", "Continuous time", "Wiener processes without `time`",
         sde(time="", states="states:\n  x: x\n").replace("wiener:", MARK + "wiener:"),
         "Wiener processes need a continuous-time spec", REJECTS),
    Case("sde-unknown-discretisation", "Continuous time", "a misspelt discretisation",
         sde(time="time: {continuous: true, dt: 0.1, discretise: " + MARK + "euler}\n"),
         "unknown discretisation 'euler'", REJECTS, "euler-maruyama"),
    Case("sde-continuous-false", "Continuous time", "`continuous: false`",
         sde(time="time: {continuous: " + MARK + "false, dt: 0.1, discretise: exact}\n"),
         "only continuous time is configured", REJECTS, "remove it"),
    Case("sde-missing-dt", "Continuous time", "a time section without dt",
         sde(time="time: " + MARK + "{continuous: true, discretise: exact}\n"),
         "time is missing the required key 'dt'", REJECTS),
    Case("sde-dt-not-positive", "Continuous time", "a step that is not positive",
         sde(time="time: {continuous: true, dt: " + MARK + "-0.1, discretise: exact}\n"),
         "time.dt must be positive", REJECTS),
    Case("sde-unknown-process", "Continuous time", "a diffusion on an undeclared Wiener process",
         sde(states="states:\n  x: {drift: -x, diffusion: {" + MARK + "V: 0.5}}\n"),
         "'V' in the diffusion of 'x' is not a Wiener process", "the schema does not cross-reference names",
         "Wiener processes: W"),
    Case("sde-wiener-in-drift", "Continuous time", "a Wiener process inside an expression",
         sde(states="states:\n  x: {drift: -x + " + MARK + "W}\n"),
         "'W' is a Wiener process, but the drift of 'x' may only use states, inputs, constants and parameters",
         "the schema does not cross-reference names"),
    Case("sde-dt-parameter", "Continuous time", "a run-time parameter as the step",
         sde(time="parameters: {h: 0.1}\ntime: {continuous: true, dt: " + MARK + "h, discretise: exact}\n"),
         "time.dt must be fixed at compile time, not a run-time parameter", "the schema does not cross-reference names"),
    Case("sde-unknown-key", "Continuous time", "a misspelt key of an SDE state",
         sde(states="states:\n  x: {drift: -x, " + MARK + "difusion: {W: 0.5}}\n"),
         "unknown key 'difusion' in state 'x'", REJECTS, "diffusion"),
)


def load(case: Case):
    """Load a case's spec; returns the TreeringcError it raises (None if it loads)."""
    from treeringc import TreeringcError, load_spec_text
    from treeringc.frontend.expr import Limits

    from treeringc import build_system, render

    try:
        loaded = load_spec_text(case.data, FILENAME, Limits(**case.limits))
        if case.compiled:
            try:
                system = build_system(loaded)
                if case.language is not None:
                    render(system, case.language)
            except TreeringcError as exc:
                exc.attach_source(FILENAME, case.data.decode("utf-8"))
                raise
    except TreeringcError as exc:
        return exc
    return None


def _example_output(case: Case) -> str:
    error = load(case)
    assert error is not None, case.id
    return error.format()


def _fence(text: str) -> str:
    return "```\n" + text + "\n```\n"


def render_errors_doc() -> str:
    """docs/errors.md: every error class with an example message."""
    lines = [
        "# treeringc error messages",
        "",
        "<!-- Generated by `PYTHONPATH=. python tests/error_catalog.py` from the table in",
        "     tests/error_catalog.py; tests/test_error_catalog.py fails when this file is stale. -->",
        "",
        "Every user error prints `FILE:LINE:COL: error: message` (1-based; inside an expression, the column",
        "of the offending token), then the offending line with a caret under the column, then an optional",
        "`note:` line with a hint. Exit codes: 0 success, 1 outputs out of date (`--check`), 2 spec, usage",
        "or output error (nothing is written), 3 internal error (a bug: please report it; `--debug` shows",
        "the traceback), 130 interrupted (nothing is written).",
        "",
        "The error classes (`treeringc.errors`): `SpecError` (a spec problem at one location; every entry",
        "below), `NoClosureError` (a `SpecError`: TreeRing exhausted a budget), `OutputError` (an output",
        "could not be written; nothing was changed) and their base `TreeringcError`. Anything else escaping",
        "the compiler is an internal error.",
        "",
        "Each entry says whether the JSON Schema (`treeringc schema`, docs/spec.schema.json) reports the",
        "same problem in an editor; docs/schema.md explains what a schema cannot see.",
        "",
    ]
    lines += _limits_table()
    group = None
    for case in CASES:
        if case.group != group:
            group = case.group
            lines += [f"## {group}", ""]
        schema = {REJECTS: "schema: rejected too", UNPARSED: "schema: not applicable (no YAML data)"}.get(
            case.schema, f"schema: not visible ({case.schema})")
        lines += [f"### `{case.id}`: {case.what}", "", f"_{schema}_", "", _fence(_example_output(case))]
    lines += ["## Beyond the loader", ""]
    for title, text in extra_examples():
        lines += [f"### {title}", "", _fence(text)]
    return "\n".join(lines).rstrip("\n") + "\n"


def _limits_table():
    """The limits that keep hostile specs from hanging the compiler, read from the code's defaults."""
    import dataclasses

    from treeringc.frontend.expr import Limits
    from treeringc.algebra.treering import Budget
    from treeringc.frontend.yamltree import MAX_YAML_DEPTH

    from treeringc.options import LIMIT_HELP, limit_flag

    flags = {"max_moments": "--max-moments", "max_degree": "--max-degree", "max_seconds": "--max-seconds",
             **{name: limit_flag(name) for name in LIMIT_HELP}}
    meaning = {
        "max_exponent": "largest exponent in an expression (nested powers multiply)",
        "max_length": "characters in one expression",
        "max_depth": "nesting of parentheses, signs and powers in one expression",
        "max_nodes": "operators and operands in one expression",
        "max_terms": "monomials of one expression once expanded (an upper bound)",
        "max_digits": "significant digits of one numeric literal",
        "max_constant_bits": "bits of an exact constant such as 3^64",
        "max_requested_moments": "moments a spec may list (order groups included)",
        "max_spec_bytes": "bytes of a spec file",
        "max_moments": "moments in the completed basis (TreeRing)",
        "max_degree": "total degree of a basis moment (TreeRing)",
        "max_seconds": "seconds of the whole compile (reading, lifting, laws, TreeRing, exponential, tables, "
                       "rendering)",
    }
    rows = [("YAML depth", str(MAX_YAML_DEPTH), "", "nesting of YAML mappings and lists (fixed: PyYAML composes "
             "recursively, and a spec is at most four levels deep)")]
    for source in (Limits(), Budget()):
        for f in dataclasses.fields(source):
            value = getattr(source, f.name)
            rows.append((f.name, f"{value:g}" if isinstance(value, float) else str(value), flags.get(f.name, ""),
                         meaning[f.name]))
    table = ["## Limits", "", "| limit | default | flag | bounds |", "|---|---|---|---|"]
    table += [f"| {name} | {value} | {'`' + flag + '`' if flag else ''} | {text} |" for name, value, flag, text in rows]
    return table + [""]


GROWING = spec(states="states:\n  x: x^2 + w\n")


def extra_examples():
    """(title, output) of the errors raised after loading: budgets, outputs, warnings, internal errors."""
    import tempfile

    from treeringc import NoClosureError, TreeringcError, build_system, load_spec_text

    from treeringc import render
    from treeringc.cli import INTERRUPTED_MESSAGE, internal_error_message
    from treeringc.pipeline import Options
    from treeringc.algebra.treering import Budget
    from treeringc.build.writer import plan, write

    examples = []
    growing = load_spec_text(GROWING.encode(), FILENAME)
    for title, budget in (("NoClosureError: the degree budget (x' = x^2 + w, --max-degree 16)", Budget(max_degree=16)),
                          ("NoClosureError: the moment budget (--max-moments 3)", Budget(max_moments=3))):
        try:
            build_system(growing, Options(budget=budget))
        except NoClosureError as exc:
            examples.append((title, exc.format()))
    from treeringc import budget as time_budget
    with time_budget.running(0.001):     # spent before the first phase: the stop is the same on every machine
        time.sleep(0.01)
        try:
            build_system(growing)
        except time_budget.BudgetExceeded as exc:
            examples.append(("BudgetExceeded: the time budget ran out (--max-seconds; every phase checks it)",
                             exc.format()))
    for title, text in (
            ("NoClosureError: an SDE without a finite closure under the generator (dx = x^2 dt + dW)",
             sde(states="states:\n  x: {drift: x^2, diffusion: {W: 1}}\n")),):
        try:
            build_system(load_spec_text(text.encode(), FILENAME), Options(budget=Budget(max_degree=16)))
        except TreeringcError as exc:
            examples.append((title, exc.format()))
    try:
        load_spec_text(spec(states="states:\n  x: x + z\n  y: y^0.5\n",
                            disturbances="disturbances:\n  w: {dist: normal, std: 0}\n").encode(), FILENAME)
    except TreeringcError as exc:
        examples.append(("Several independent errors are reported together (in file order)", exc.format()))
    unused = load_spec_text(spec(extra="inputs: [u]\n").encode(), FILENAME)
    examples.append(("Warning: an input that is never used (compilation goes on)", "\n".join(unused.warnings)))
    examples.append(("Note: states without an initial law (printed after a successful compile)",
                     "\n".join(unused.notes)))
    files = render(build_system(load_spec_text(spec().encode(), FILENAME)), "python")
    previous = os.getcwd()
    with tempfile.TemporaryDirectory() as directory:
        os.chdir(directory)
        try:
            Path("spec.yaml").write_text(spec())
            Path("taken").write_text("a file, not a directory\n")
            for title, output, protect in (
                ("OutputError: the output is the spec itself (compile demo.py -o demo.py)", "demo.py", "demo.py"),
                ("OutputError: the output directory is a file (-o taken)", "taken", None),
            ):
                if protect:
                    Path(protect).write_text(spec())
                try:
                    write(plan(files, output), protect=[Path(protect)] if protect else [])
                except TreeringcError as exc:
                    examples.append((title, exc.format()))
        finally:
            os.chdir(previous)
    examples.append(("Interrupted (Ctrl-C, exit code 130)", INTERRUPTED_MESSAGE))
    examples.append(("Internal error (exit code 3)",
                     internal_error_message(RuntimeError("example"), debug=False)))
    return examples


DOC_PATH = Path(__file__).resolve().parent.parent / "docs" / "errors.md"

if __name__ == "__main__":
    DOC_PATH.write_text(render_errors_doc())
    print(f"wrote {DOC_PATH}")
