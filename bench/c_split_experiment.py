"""Prototype: split the generated advance_ body into noinline chunk functions of N outputs each."""
import re, sys
src, n_chunk, out_path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
text = open(src).read()
start = text.index("DUBINS_O6_INLINE_ void dubins_o6_advance_")
body_start = text.index("{", start) + 1
end = text.index("\n}\n", body_start)
body = text[body_start:end]
stmts = [s.strip() for s in body.split(";") if s.strip()]
loads, prods, outs = {}, {}, []
for s in stmts:
    s2 = re.sub(r"/\*.*?\*/", "", s, flags=re.S).strip()
    if s2.startswith("const double m"):
        loads[s2.split()[2]] = s2
    elif s2.startswith("const double p"):
        prods[s2.split()[2]] = s2
    elif s2.startswith("out["):
        outs.append(s2)
chunks = [outs[i:i + n_chunk] for i in range(0, len(outs), n_chunk)]
fns = []
for c, chunk in enumerate(chunks):
    need_p = set()
    for s in chunk:
        need_p |= set(re.findall(r"\bp\d+\b", s))
    need_m = set()
    for s in chunk + [prods[p] for p in need_p]:
        need_m |= set(re.findall(r"\bm\d+\b", s))
    lines = [f"static __attribute__((noinline)) void chunk{c}(const double *m, double *out)", "{"]
    lines += [f"    {loads[k]};" for k in sorted(need_m, key=lambda k: int(k[1:]))]
    lines += [f"    {prods[k]};" for k in sorted(need_p, key=lambda k: int(k[1:]))]
    lines += [f"    {s};" for s in chunk]
    lines.append("}")
    fns.append("\n".join(lines))
new_body = "\n{\n    double next[DUBINS_O6_N_MOMENTS];\n    int k;\n    (void)u;\n" + "".join(
    f"    chunk{c}(m, next);\n" for c in range(len(chunks))) + "    for (k = 0; k < DUBINS_O6_N_MOMENTS; ++k) out[k] = next[k];\n"
out = text[:start] + "\n\n".join(fns) + "\n\n" + text[start:body_start - 1] + new_body + text[end:]
open(out_path, "w").write(out)
