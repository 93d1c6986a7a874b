"""How close can any data-driven step get to the straight-line step on small bases? (issue 17's "table
within 2x where both exist").

    python bench/bench_table_floor.py [--cases car2 car3 car4 angles3 linear3 stress1] [--trials 30] [--rounds 5]

bench_c_table.py measures the shipped table step against the straight-line step; on the smallest bases (20
to 60 moments, where `auto` keeps straight-line code) a forced table step still runs 2-2.5x slower. This
script asks whether a different table layout would close that gap. For each case it builds, with the same
harness (100 steps of `step` from m0[k] = 1/(1+k), best of --trials, gcc -O2, one executable per step, the
executables run in turn --rounds times), the shipped straight-line and table steps and these layouts of the
same terms:

- `csr`: each row one written-out sum of coefficient * x[index] per row shape (no input-group loads: every
  (input monomial, value) pair a term reads is computed once per step into x, so a term is one coefficient,
  one index, one value);
- `paired`: as csr, but terms of one row with the same |coefficient| share it, c * (x[i] +- x[j]) (the
  straight-line printer's factoring: fewer multiplications and coefficient loads);
- `paired+packed`: as paired, two 16-bit indices per 32-bit word (half the index loads);
- `shared sums` and `shared sums+packed`: a row's terms of one |coefficient| summed first, each signed sum
  computed once for every row that reads it (the shipped step's factoring, without its interleaved rows and
  its loop over long rows);
- `unrolled` versions of csr and paired+packed: no row loops at all, every row one statement, the tables read
  through a volatile pointer so that gcc cannot fold them back into straight-line code (what remains is the
  cost of the data itself: an index and a coefficient per term).

(`csr` writes rows of up to 40 terms as one expression, which falls off a cliff on the larger bases: the
reason the shipped step caps written-out rows at c_table.SHORT_ROW units.) It prints ns per step, the ratio
to the straight-line step, and the normwise difference of the trajectories after 100 steps (max |diff| /
max |value|, against the straight-line step). Every layout is checked: a difference above 1e-12 is an error.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_c_table import TIMING_HEAD, spec_text  # noqa: E402
from treeringc import build_system, load_spec
from treeringc import render  # noqa: E402
from treeringc.options import Options  # noqa: E402
from treeringc.backends.shared import c_table  # noqa: E402
from treeringc.backends.c.printer import CPrinter  # noqa: E402
from treeringc.backends.shared.c_step import CoefficientNames  # noqa: E402

STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
HARNESS = TIMING_HEAD + r"""static double traj[101 * NM], u[100 * NI];
int main(void)
{{
    double best = 1e30;
    int k, t, trial;
    for (k = 0; k < 100 * NI; ++k) u[k] = 0.01 * (k % 7);
    for (k = 0; k < NM; ++k) traj[k] = 1.0 / (1.0 + k);
    for (trial = 0; trial < {trials}; ++trial) {{
        double t0 = now();
        for (t = 0; t < 100; ++t) {name}_step(traj + t * NM, u + t * NI, traj + (t + 1) * NM);
        if (now() - t0 < best) best = now() - t0;
    }}
    printf("%.3f\n", 1e7 * best);
    for (k = 0; k < NM; ++k) printf("%.17g\n", traj[100 * NM + k]);
    return 0;
}}
"""


def _balanced(parts):
    if len(parts) == 1:
        return parts[0]
    half = (len(parts) + 1) // 2
    return f"({_balanced(parts[:half])} + {_balanced(parts[half:])})"


def _row_units(terms, paired):
    """A row's terms as (singles, sums, differences): c * x[i], c * (x[i] + x[j]), c * (x[i] - x[j])."""
    if not paired:
        return [(c, i) for c, i in terms], [], []
    by_magnitude = defaultdict(list)
    for c, i in terms:
        by_magnitude[abs(c)].append((c, i))
    singles, sums, differences = [], [], []
    for magnitude, members in by_magnitude.items():
        plus = [i for c, i in members if c > 0]
        minus = [i for c, i in members if c < 0]
        while plus and minus:
            differences.append((magnitude, plus.pop(), minus.pop()))
        while len(plus) >= 2:
            sums.append((magnitude, plus.pop(), plus.pop()))
        while len(minus) >= 2:
            sums.append((-magnitude, minus.pop(), minus.pop()))
        singles += [(magnitude, i) for i in plus] + [(-magnitude, i) for i in minus]
    return singles, sums, differences


def _factored(terms, sums):
    """A row's terms with those of one |coefficient| summed first: c * x[i] stays, c * (x[i] + x[j] - x[k])
    becomes c * s with s a signed sum shared by every row that has it (its index: -1 - its number)."""
    by_magnitude = defaultdict(list)
    for c, i in terms:
        by_magnitude[abs(c)].append((1 if c > 0 else -1, i))
    units = []
    for magnitude, members in by_magnitude.items():
        if len(members) == 1:
            units.append((magnitude * members[0][0], members[0][1]))
            continue
        members = sorted(members, key=lambda m: (-m[0], m[1]))
        sign = members[0][0]
        key = tuple((s * sign, i) for s, i in members)
        key = tuple(sorted(key, key=lambda m: (-m[0], m[1])))
        units.append((magnitude * sign, SUM_BASE + sums.setdefault(key, len(sums))))
    return units


SUM_BASE = 1 << 20


def variant_source(system, paired: bool, pack: int, unrolled: bool, shared: bool = False) -> str:
    """A C step NAME_step(m, u, out) over the layout described in the module docstring."""
    printer = CPrinter()
    table = c_table.context(system, printer, printer.function_name, CoefficientNames)
    n = system.n_moments
    used = table["used_atoms"]
    powers = {tuple(t.input_powers[j] for j in used) for terms in system.updates for t in terms}
    groups, group_links = c_table.input_monomials(sorted(powers), len(used))
    group_of = {p: g for g, p in enumerate(groups)}
    values, product_links = c_table.moment_products({t.factors for terms in system.updates for t in terms}, n)
    column = {f: k for k, f in enumerate(values)}
    weighted_pairs = {}

    def index(term):
        g, c = group_of[tuple(term.input_powers[j] for j in used)], column[term.factors]
        return c if g == 0 else len(values) + weighted_pairs.setdefault((g, c), len(weighted_pairs))

    rows = [[(t.coefficient, index(t)) for t in terms] for terms in system.updates]
    n_plain = len(values) + len(weighted_pairs)
    sums = {}
    if shared:
        rows = [_factored(terms, sums) for terms in rows]
    sum_order = sorted(sums, key=lambda members: (sum(1 for sign, _ in members if sign > 0), len(members), sums[members]))
    renumber = {sums[members]: n_plain + k for k, members in enumerate(sum_order)}
    rows = [[(c, renumber[i - SUM_BASE] if i >= SUM_BASE else i) for c, i in terms] for terms in rows]
    shapes = defaultdict(list)
    for row, terms in enumerate(rows):
        singles, pairs, differences = _row_units(terms, paired)
        shapes[(len(singles), len(pairs), len(differences))].append((row, singles, pairs, differences))
    order, coefficients, indices, classes = [], [], [], []
    for shape in sorted(shapes):
        width = shape[0] + 2 * shape[1] + 2 * shape[2]
        padded = -(-width // pack) * pack
        for row, singles, pairs, differences in shapes[shape]:
            order.append(row)
            for c, i in singles:
                coefficients.append(c)
                indices.append(i)
            for c, i, j in pairs + differences:
                coefficients.append(c)
                indices += [i, j]
            indices += [0] * (padded - width)
        classes.append((shape, len(shapes[shape]), sum(shape), padded // pack))
    word = {1: "unsigned short", 2: "unsigned int"}[pack]
    words = [sum(i << (16 * q) for q, i in enumerate(indices[k:k + pack])) for k in range(0, len(indices), pack)]
    prefix = system.name
    lines = ["#include <math.h>", "#include <stddef.h>", f'#include "{prefix}.h"',
             f"static const unsigned short order_[{n}] = {{{', '.join(map(str, order))}}};",
             f"static const double coefficient_[{len(coefficients)}] = {{{', '.join(repr(float(c)) for c in coefficients)}}};",
             f"static const {word} index_[{len(words)}] = {{{', '.join(f'{w}u' for w in words)}}};"]
    if product_links:
        lines += [f"static const unsigned short product_parent_[{len(product_links)}] = {{{', '.join(str(p) for p, _ in product_links)}}};",
                  f"static const unsigned short product_factor_[{len(product_links)}] = {{{', '.join(str(f) for _, f in product_links)}}};"]
    pair_list = sorted(weighted_pairs, key=weighted_pairs.get)
    if pair_list:
        lines += [f"static const unsigned short pair_group_[{len(pair_list)}] = {{{', '.join(str(g) for g, _ in pair_list)}}};",
                  f"static const unsigned short pair_value_[{len(pair_list)}] = {{{', '.join(str(c) for _, c in pair_list)}}};"]
    qualifier = "*volatile" if unrolled else "*const"
    lines += [f"void {prefix}_step(const double *m, const double *u, double *out)", "{",
              f"    double x[{n_plain + len(sums)}], w[{len(groups)}], a[{max(1, len(used))}];",
              f"    const double {qualifier} coefficients = coefficient_;",
              f"    const {word} {qualifier} indices = index_;",
              f"    const unsigned short {qualifier} rows = order_;",
              "    const double *cf = coefficients;", f"    const {word} *ix = indices;",
              "    const unsigned short *row = rows;", "    const size_t stride = 1;", "    size_t k, r;",
              "    (void)u; (void)stride; (void)k; (void)r; (void)a; (void)w;",
              f"    for (k = 0; k < {n}; ++k) x[k] = m[k];", f"    x[{n}] = 1.0;"]
    if product_links:
        lines.append(f"    for (k = 0; k < {len(product_links)}; ++k) x[{n + 1} + k] = x[product_parent_[k]] * x[product_factor_[k]];")
    lines += [f"    a[{atom['slot']}] = {atom['value']};" for atom in table["atoms"]]
    lines.append("    w[0] = 1.0;")
    lines += [f"    w[{g + 1}] = w[{parent}] * a[{atom}];" for g, (parent, atom) in enumerate(group_links)]
    if pair_list:
        lines.append(f"    for (k = 0; k < {len(pair_list)}; ++k) x[{len(values)} + k] = w[pair_group_[k]] * x[pair_value_[k]];")

    if sums:
        members = [i for key in sum_order for _, i in key]
        lines.insert(6, f"static const unsigned short sum_member_[{len(members)}] = {{{', '.join(map(str, members))}}};")
        lines.append("    {")
        lines.append("        const unsigned short *sm = sum_member_;")
        lines.append(f"        double *s = x + {n_plain};")
        shapes_of_sums = defaultdict(int)
        for key in sum_order:
            shapes_of_sums[(sum(1 for sign, _ in key if sign > 0), len(key))] += 1
        for (n_plus, length), count in sorted(shapes_of_sums.items()):
            plus = " + ".join(f"x[sm[{q}]]" for q in range(n_plus))
            minus = " - ".join(f"x[sm[{q}]]" for q in range(n_plus, length))
            text = f"({plus}) - {minus}" if minus else plus
            lines.append(f"        for (r = 0; r < {count}; ++r, ++s, sm += {length}) *s = {text};")
        lines.append("    }")

    def value(q: int) -> str:
        if pack == 1:
            return f"x[ix[{q}]]"
        slot, half = divmod(q, 2)
        return f"x[ix[{slot}] & 0xFFFFu]" if half == 0 else f"x[ix[{slot}] >> 16]"

    for (n_single, n_sum, n_difference), count, n_coefficients, n_words in classes:
        parts, q, c = [], 0, 0
        for kind in ["single"] * n_single + ["+"] * n_sum + ["-"] * n_difference:
            if kind == "single":
                parts.append(f"cf[{c}] * {value(q)}")
                q += 1
            else:
                parts.append(f"cf[{c}] * ({value(q)} {kind} {value(q + 1)})")
                q += 2
            c += 1
        body = _balanced(parts) if parts else "0.0"
        if not unrolled:
            lines.append(f"    for (r = 0; r < {count}; ++r, ++row, cf += {n_coefficients}, ix += {n_words}) "
                         f"out[*row] = {body};")
            continue
        for r in range(count):
            text = body.replace("cf[", f"cf[{r * n_coefficients} + ").replace("ix[", f"ix[{r * n_words} + ")
            lines.append(f"    out[row[{r}]] = {text};")
        lines.append(f"    row += {count}; cf += {count * n_coefficients}; ix += {count * n_words};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def build(directory: Path, system, step_source: str, header: str, trials: int) -> Path:
    directory.mkdir(parents=True)
    (directory / f"{system.name}.h").write_text(header)
    (directory / "step.c").write_text(step_source)
    (directory / "main.c").write_text(HARNESS.format(name=system.name, P=system.name.upper(), trials=trials))
    subprocess.run(["gcc", *STRICT, "-I", str(directory), str(directory / "step.c"), str(directory / "main.c"),
                    "-o", str(directory / "run"), "-lm"], check=True, capture_output=True)
    return directory / "run"


def measure(executables, rounds: int):
    """(best ns per step, final moments) of each executable, run round-robin `rounds` times (the machine's
    load drifts; interleaving lets every layout see the same conditions)."""
    best = [float("inf")] * len(executables)
    results = [None] * len(executables)
    for _ in range(rounds):
        for k, executable in enumerate(executables):
            lines = subprocess.run([str(executable)], check=True, capture_output=True, text=True).stdout.split()
            best[k] = min(best[k], float(lines[0]))
            results[k] = np.array([float(v) for v in lines[1:]])
    return best, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["car2", "car3", "car4", "angles3", "linear3", "stress1"])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=5, help="runs of each executable, interleaved (best kept)")
    args = parser.parse_args()
    layouts = [("table (shipped)", None), ("csr", (False, 1, False)), ("paired", (True, 1, False)),
               ("paired+packed", (True, 2, False)), ("shared sums", (False, 1, False, True)),
               ("shared sums+packed", (False, 2, False, True)), ("csr unrolled", (False, 1, True)),
               ("paired+packed unrolled", (True, 2, True))]
    print("ns per step of one trajectory (100 steps, best of trials, gcc -O2); ratio to the straight-line step")
    print(f"{'spec':8s} {'moments':>7s} {'terms':>6s} {'straight':>9s}  " + "  ".join(f"{name:>22s}" for name, _ in layouts))
    failed = False
    with tempfile.TemporaryDirectory() as scratch:
        for case in args.cases:
            spec = Path(scratch) / f"{case}.yaml"
            spec.write_text(spec_text(case))
            system = build_system(load_spec(str(spec)))
            shipped = {style: {g.name: g.content for g in render(system, "c", options=Options(step_style=style))}
                       for style in ("straight", "table")}
            header = shipped["straight"][f"{system.name}.h"]
            sources = [shipped["straight"][f"{system.name}.c"]] + [
                shipped["table"][f"{system.name}.c"] if layout is None else variant_source(system, *layout)
                for _, layout in layouts]
            executables = [build(Path(scratch) / case / str(k), system, source, header, args.trials)
                           for k, source in enumerate(sources)]
            best, results = measure(executables, args.rounds)
            cells = []
            for seconds, result in zip(best[1:], results[1:]):
                normwise = np.max(np.abs(result - results[0])) / np.max(np.abs(results[0]))
                failed |= not normwise <= 1e-12
                cells.append(f"{seconds:8.1f} {seconds / best[0]:5.2f}x {normwise:7.1e}")
            print(f"{case:8s} {system.n_moments:7d} {sum(map(len, system.updates)):6d} {best[0]:9.1f}  " + "  ".join(
                f"{cell:>22s}" for cell in cells), flush=True)
    if failed:
        sys.exit("error: a layout's trajectory differs from the straight-line step's by more than 1e-12")


if __name__ == "__main__":
    main()
