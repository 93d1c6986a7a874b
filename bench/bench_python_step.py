"""The generated Python module on one trajectory (no batch axes) and on batches, today's template against
the template of an earlier revision, measured in the same run; plus the other fast path considered, the
update as dense matrix products on precomputed moment products.

Run: python bench/bench_python_step.py [--baseline REV] [--spec FILE ...] [--steps T] [--smoke]
The baseline module is written by the baseline revision's own compiler (its code and templates, taken out
of git with `git archive`, run in a child process), in raw coordinates as then; today's module is rendered
in raw coordinates too, so that both run the same moment system. Prints microseconds per step for `step` on one moment vector, `propagate` of one trajectory (per step),
and `step` on a batch of 1000 (per call), old and new, with ratios. Goal (issue 17): >= 4x on one
trajectory of the paper's car, batches no slower.
"""
from __future__ import annotations

import argparse
import importlib.util
import io
import os
import subprocess
import sys
import tarfile
import tempfile
import timeit
from pathlib import Path

import numpy as np

from treeringc import Options, build_system, load_spec

from treeringc import render

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SPECS = [ROOT / "specs" / "dubins.yaml", ROOT / "specs" / "unicycle_inputs.yaml",
                 ROOT / "bench" / "specs" / "dubins_order4.yaml"]


RAW = Options(central=False)


def import_path(path: Path, label: str):
    spec = importlib.util.spec_from_file_location(f"{label}_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def load_module(system, directory: Path, label: str):
    (generated,) = render(system, "python", options=RAW)
    path = directory / f"{label}_{generated.name}"
    path.write_text(generated.content)
    return import_path(path, label)


def old_compiler(directory: Path, revision: str) -> Path:
    """The tree of `revision` (its treeringc and its templates), unpacked into `directory`: a template alone no
    longer fits today's printer, as each revision's templates go with its own printer."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision], capture_output=True, check=True).stdout
    target = directory / f"treeringc_{revision}"
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(target)
    return target


def load_old_module(compiler: Path, spec_path: Path, directory: Path, label: str):
    """The spec compiled to Python by the old compiler in a child process, then imported here."""
    out = directory / f"{label}_{spec_path.stem}"
    command = [sys.executable, "-c", "import sys; from treeringc.cli import run; sys.exit(run(sys.argv[1:]))",
               "compile", str(spec_path), "--lang", "python", "--raw", "-o", str(out)]
    subprocess.run(command, check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(compiler)})
    (path,) = out.glob("*.py")
    return import_path(path, label)


class MatrixStep:
    """The update as data: every distinct product of moments is computed by fancy indexing, then each
    group of terms sharing input powers is one dense matrix-vector product, scaled by its input factor."""

    def __init__(self, system):
        self.system = system
        products = sorted({t.factors for terms in system.updates for t in terms}, key=lambda f: (len(f), f))
        column = {f: k for k, f in enumerate(products)}
        width = max((len(f) for f in products), default=0)
        # products padded with a column of ones (index n) so that one fancy-index product covers them all
        self.index = np.full((len(products), max(width, 1)), system.n_moments)
        for k, f in enumerate(products):
            self.index[k, :len(f)] = f
        groups = sorted({t.input_powers for terms in system.updates for t in terms})
        self.powers = groups
        self.matrices = []
        for powers in groups:
            matrix = np.zeros((system.n_moments, len(products)))
            for k, terms in enumerate(system.updates):
                for t in terms:
                    if t.input_powers == powers:
                        matrix[k, column[t.factors]] += t.coefficient
            self.matrices.append(matrix)

    def atoms(self, u):
        values = []
        for atom in self.system.input_atoms:
            phase = sum(c * u[i] for i, c in atom.phase) + atom.offset
            values.append(phase if atom.kind == "input" else getattr(np, atom.kind)(phase))
        return values

    def step(self, m, u=None):
        padded = np.append(m, 1.0)
        p = padded[self.index].prod(axis=1)
        atoms = self.atoms(u) if u is not None else []
        out = np.zeros(self.system.n_moments)
        for powers, matrix in zip(self.powers, self.matrices):
            scale = 1.0
            for a, e in zip(atoms, powers):
                if e:
                    scale *= a ** e
            out += scale * (matrix @ p)
        return out


def per_call(function, number: int) -> float:
    """Best of 5 repeats, microseconds per call."""
    return min(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="1d90324", help="revision whose Python template is the baseline")
    parser.add_argument("--spec", action="append", type=Path, help="spec(s) to measure (default: three)")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes: only checks that the script runs (tests/test_bench_smoke.py)")
    args = parser.parse_args()
    calls, batch_size = (2000, 5, 50), 1000         # per timing repeat: step, propagate, batch step
    if args.smoke:
        args.spec, args.steps, calls, batch_size = args.spec or DEFAULT_SPECS[:1], 5, (5, 1, 1), 10
    rng = np.random.default_rng(0)
    print(f"baseline: the compiler of {args.baseline}; microseconds, best of 5")
    print(f"{'spec':16s} {'moments':>7s} {'case':28s} {'old':>9s} {'new':>9s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as scratch:
        directory = Path(scratch)
        compiler = old_compiler(directory, args.baseline)
        for spec_path in args.spec or DEFAULT_SPECS:
            system = build_system(load_spec(str(spec_path)), RAW)
            old = load_old_module(compiler, Path(spec_path).resolve(), directory, "old")
            new = load_module(system, directory, "new")
            assert list(old.MOMENTS) == list(new.MOMENTS), "the baseline's basis differs: not the same system"
            matrix = MatrixStep(system)
            m = new.initial_moments() if all(s.law is not None for s in system.initial_states) else \
                new.initial_moments(**{name: 0.5 for name in system.declared_states})
            n_inputs = len(system.inputs)
            u = rng.normal(size=n_inputs) * 0.1 if n_inputs else None
            inputs = rng.normal(size=(args.steps, n_inputs)) * 0.1 if n_inputs else None
            batch_m = np.broadcast_to(m, (batch_size, m.shape[-1])).copy()
            batch_u = rng.normal(size=(batch_size, n_inputs)) * 0.1 if n_inputs else None
            cases = [
                ("step, one trajectory", lambda mod: (lambda: mod.step(m, u)), calls[0]),
                (f"propagate T={args.steps}, per step",
                 lambda mod: (lambda: mod.propagate(m, args.steps, inputs)), calls[1]),
                (f"step, batch of {batch_size} (call)", lambda mod: (lambda: mod.step(batch_m, batch_u)), calls[2]),
            ]
            for name, make, number in cases:
                t_old, t_new = per_call(make(old), number), per_call(make(new), number)
                if name.startswith("propagate"):
                    t_old, t_new = t_old / args.steps, t_new / args.steps
                print(f"{system.name:16s} {system.n_moments:7d} {name:28s} {t_old:9.2f} {t_new:9.2f} "
                      f"{t_old / t_new:5.1f}x")
            t_matrix = per_call(lambda: matrix.step(m, u), calls[0])
            t_old = per_call(lambda: old.step(m, u), calls[0])
            print(f"{system.name:16s} {system.n_moments:7d} {'(option) matrix-product step':28s} {t_old:9.2f} "
                  f"{t_matrix:9.2f} {t_old / t_matrix:5.1f}x")
            assert np.allclose(matrix.step(m, u), new.step(m, u), rtol=1e-12, atol=1e-12)
            single, batched = new.propagate(m, args.steps, inputs), new.propagate(m[None, :], args.steps,
                                                                                 None if inputs is None else inputs[:, None, :])
            worst = np.max(np.abs(single - batched[:, 0]) / np.maximum(np.abs(batched[:, 0]), 1e-300))
            print(f"{system.name:16s} {'':7s} one trajectory vs batched path: max relative difference {worst:.1e}")


if __name__ == "__main__":
    sys.exit(main())
