"""Experiment (not part of the compiler): how much faster gcc gets when the generated step is split.

The C backend emits each step as one straight-line function (every moment loaded into a local, shared
products, one assignment per moment); gcc's register allocation on a function that size is what makes
`gcc -O2` take minutes at order 6. This script rewrites a generated file's `<name>_advance_` into noinline
chunk functions of N moments each (each loads only the moments and products its outputs read, writes into
a scratch vector that is copied out at the end, so in-place steps stay correct), and drops the batch
function so that one body is timed. It parses the generated text with regular expressions and is meant
for measuring only; the real change belongs in the C backend's printer.

    python bench/c_split_experiment.py GENERATED.c 32 split.c
    gcc -O2 -std=c99 -c split.c         # compare with the original, batch function removed likewise
"""
from __future__ import annotations

import re
import sys


def split(text: str, per_chunk: int) -> str:
    match = re.search(r"^(\w+)_INLINE_ void (\w+)_advance_\(", text, flags=re.M)
    prefix, name = match.group(1), match.group(2)
    start = match.start()
    body_start = text.index("{", start) + 1
    end = text.index("\n}\n", body_start)
    loads, products, outputs = {}, {}, []
    for statement in text[body_start:end].split(";"):
        statement = re.sub(r"/\*.*?\*/", "", statement, flags=re.S).strip()
        if statement.startswith("const double m"):
            loads[statement.split()[2]] = statement
        elif statement.startswith("const double p"):
            products[statement.split()[2]] = statement
        elif statement.startswith("out["):
            outputs.append(statement)
    chunks = [outputs[i:i + per_chunk] for i in range(0, len(outputs), per_chunk)]
    functions = []
    for c, chunk in enumerate(chunks):
        need_p = set().union(*(re.findall(r"\bp\d+\b", s) for s in chunk))
        need_m = set().union(*(re.findall(r"\bm\d+\b", s) for s in chunk + [products[p] for p in need_p]))
        lines = [f"static __attribute__((noinline)) void {name}_chunk{c}_(const double *m, double *out)", "{"]
        lines += [f"    {loads[k]};" for k in sorted(need_m, key=lambda k: int(k[1:]))]
        lines += [f"    {products[k]};" for k in sorted(need_p, key=lambda k: int(k[1:]))]
        lines += [f"    {s};" for s in chunk]
        functions.append("\n".join(lines + ["}"]))
    size = f"{prefix}_N_MOMENTS"
    body = (f"\n{{\n    double next[{size}];\n    int k;\n    (void)u;\n"
            + "".join(f"    {name}_chunk{c}_(m, next);\n" for c in range(len(chunks)))
            + f"    for (k = 0; k < {size}; ++k) out[k] = next[k];\n")
    result = text[:start] + "\n\n".join(functions) + "\n\n" + text[start:body_start - 1] + body + text[end:]
    batch = re.search(rf"^void {name}_step_batch\(", result, flags=re.M)
    if batch:
        cut = result.rfind("/*", 0, batch.start())
        result = result[:cut].rstrip() + "\n"
    return result


if __name__ == "__main__":
    source, per_chunk, target = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    with open(source) as handle:
        text = handle.read()
    with open(target, "w") as handle:
        handle.write(split(text, per_chunk))
