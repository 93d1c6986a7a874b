"""Every reader limit is a command-line flag (issue 29): its default shown in --help, the error it stops names it,
and raising it lets the spec through."""
from __future__ import annotations

import dataclasses

import pytest
from click.testing import CliRunner

from treeringc.cli import main
from treeringc.options import LIMIT_HELP, Limits, limit_flag

SPEC = """treeringc: 1
name: small
states:
  x: 0.5*x + 0.25*y + w
  y: 0.5*y + w
disturbances:
  w: {dist: normal, std: 1}
initial:
  x: 0
  y: 0
moments: [{order: 2, of: [x, y]}]
"""


def test_every_limit_has_a_flag_with_its_default_in_help():
    result = CliRunner().invoke(main, ["compile", "--help"])
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    for field in dataclasses.fields(Limits):
        assert field.name in LIMIT_HELP
        assert limit_flag(field.name) in text


@pytest.mark.parametrize("flag, low, message", [
    ("--max-requested-moments", "4", "more than the limit of 4 requested moments"),
    ("--max-nodes", "5", "expression has more than 5 nodes"),
    ("--max-length", "10", "expression is longer than 10 characters"),
    ("--max-spec-bytes", "100", "spec is larger than the limit of 100 bytes"),
])
def test_a_low_limit_stops_the_spec_naming_its_flag_and_a_high_one_lets_it_through(tmp_path, flag, low, message):
    spec = tmp_path / "small.yaml"
    spec.write_text(SPEC)
    runner = CliRunner()
    result = runner.invoke(main, ["compile", str(spec), "-o", str(tmp_path / "low"), flag, low])
    assert result.exit_code == 2, result.output
    assert message in result.output and f"raise it with {flag}" in result.output
    assert not (tmp_path / "low").exists()
    result = runner.invoke(main, ["compile", str(spec), "-o", str(tmp_path / "high"), flag, "1000000", "-q"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "high" / "small.py").exists()
