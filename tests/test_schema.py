"""The JSON Schema of the spec format agrees with the loader in both directions."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from conftest import ROOT, SPECS
from error_catalog import CASES, REJECTS, UNPARSED, law, spec
from schema_validator import schema_errors, yaml12_data
from treeringc import TreeringcError, load_spec_text
from treeringc.cli import main
from treeringc.frontend.schema import schema_text, spec_schema
from treeringc.frontend.yamltree import parse_yaml

SCHEMA = spec_schema()
SCHEMA_FILE = ROOT / "docs" / "spec.schema.json"

VALID = {
    "joint-laws": spec(states="states:\n  x: x + w\n  y: y + x\n  a: a\n  b: b + cos(a)\n",
                       extra="initial:\n  xy: {dist: mvnormal, of: [y, x], mean: [0, pi], cov: [[1, 0.5], [0.5, 1]]}\n"
                             "  ab:\n    dist: mixture\n    of: [a, b]\n    components:\n"
                             "      - {weight: 0.25, mean: [0, 1], cov: [[1, 0], [0, 0]]}\n"
                             "      - {weight: 0.75, mean: [1, 0], cov: [[0.5, -0.1], [-0.1, 0.2]]}\n"),
    "numbers": law("{dist: normal, mean: -0.5, std: 1e-3}"),
    "exponent-number": law("{dist: normal, mean: 2.5E+4, var: .5}"),
    "expression-number": law("{dist: normal, mean: pi/2, std: '2*0.1'}"),
    "every-family": spec(states="states:\n  x: x + a + b + c + d + e + f + g + w\n",
                         disturbances="disturbances:\n  w: {dist: normal, std: 1}\n  a: {dist: uniform, low: -1, high: 1}\n"
                                      "  b: {dist: beta, alpha: 2, beta: 3}\n  c: {dist: gamma, shape: 2, scale: 0.5}\n"
                                      "  d: {dist: exponential, rate: 3}\n  e: {dist: laplace, scale: 1}\n"
                                      "  f: {dist: discrete, values: [0, 1], probs: [0.25, 0.75]}\n"
                                      "  g: {dist: point, value: 2}\n"),
    "inputs-constants": spec(head="treeringc: 1\nname: demo\nconstants: {k: 0.5, h: 2*k}\ninputs: [u]\n",
                             states="states:\n  x: k*x + h*u + w\n  theta: theta + u\n"),
    "groups": spec(states="states:\n  x: x + w\n  y: y + x\n", moments="moments: [{order: 2, of: [x, y]}]\n",
                   extra="initial:\n  x: {dist: normal, std: 1}\n  y: 0\ndependent: [[x, y]]\n"
                         "outputs: {mean: [x, y], covariance: [x, y]}\nform: unreduced\n"),
    "quoted-boolean-name": spec(states='states:\n  "on": on + w\n', moments='moments: ["on"]\n'),
}


def test_schema_command_prints_the_committed_schema():
    result = CliRunner().invoke(main, ["schema"])
    assert result.exit_code == 0
    assert result.output == schema_text()
    assert SCHEMA_FILE.read_text() == result.output, "regenerate: treeringc schema > docs/spec.schema.json"
    assert json.loads(result.output)["$schema"] == "http://json-schema.org/draft-07/schema#"


def test_schema_does_not_depend_on_the_running_python():
    """The schema lists fixed name tables; on this interpreter they are exactly the loader's."""
    from treeringc.frontend.names import RESERVED, RESERVED_FIXED

    assert RESERVED == RESERVED_FIXED
    assert set(SCHEMA["properties"]["name"]["not"]["enum"]) >= RESERVED_FIXED


def test_dubins_modeline_points_at_the_committed_schema():
    first = (ROOT / "specs" / "dubins.yaml").read_text().splitlines()[0]
    assert first == "# yaml-language-server: $schema=../docs/spec.schema.json"


@pytest.mark.parametrize("path", SPECS, ids=[p.name for p in SPECS])
def test_every_shipped_spec_validates(path):
    data = path.read_bytes()
    load_spec_text(data, path.name)
    assert schema_errors(SCHEMA, yaml12_data(parse_yaml(data, path.name))) == []


@pytest.mark.parametrize("name", sorted(VALID))
def test_valid_specs_pass_loader_and_schema(name):
    data = VALID[name].encode()
    load_spec_text(data, "spec.yaml")
    assert schema_errors(SCHEMA, yaml12_data(parse_yaml(data, "spec.yaml"))) == []


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_catalogue_verdicts_hold_for_the_schema(case):
    """REJECTS: both reject; UNPARSED: the YAML layer rejects (no data); otherwise the recorded reason says
    why the schema cannot see the problem, and the schema must indeed accept the data."""
    if case.schema == UNPARSED:
        with pytest.raises(TreeringcError):
            parse_yaml(case.data, "spec.yaml")
        return
    data = yaml12_data(parse_yaml(case.data, "spec.yaml"))
    errors = schema_errors(SCHEMA, data)
    if case.schema == REJECTS:
        assert errors, f"{case.id}: the schema accepts a spec the loader rejects"
    else:
        assert errors == [], f"{case.id}: the schema now rejects it ({errors[:2]}): mark it '{REJECTS}'"


def test_own_validator_agrees_with_jsonschema():
    """Where the jsonschema package is installed, it confirms the schema is valid draft-07 and that the
    test validator decides every catalogue and valid spec the same way."""
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.Draft7Validator.check_schema(SCHEMA)
    validator = jsonschema.Draft7Validator(SCHEMA)
    texts = [c.data for c in CASES if c.schema != UNPARSED] + [v.encode() for v in VALID.values()]
    texts += [p.read_bytes() for p in SPECS]
    for data in texts:
        value = yaml12_data(parse_yaml(data, "spec.yaml"))
        if _has_non_finite(value):
            # JSON has no NaN/inf; jsonschema would compare them as floats, the test validator refuses them
            assert schema_errors(SCHEMA, value)
            continue
        assert bool(schema_errors(SCHEMA, value)) == (not validator.is_valid(value)), data[:200]


def _has_non_finite(value) -> bool:
    if isinstance(value, dict):
        return any(_has_non_finite(v) for v in value.values())
    if isinstance(value, list):
        return any(_has_non_finite(v) for v in value)
    return isinstance(value, float) and value != value or value in (float("inf"), float("-inf"))
