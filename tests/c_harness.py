"""Building and running the generated C/C++ in tests: driver programs that talk through stdin/stdout text.

A driver reads, whitespace separated: x0 (N_STATES), m0 (N_MOMENTS), the inputs of STEPS steps
(STEPS x N_INPUTS), then BATCH moment vectors and BATCH input vectors. It prints tagged rows of %.17g numbers:
`names`, `initial` (point start at x0), `propagate` (STEPS + 1 rows), `step` (out-of-place steps chained
from m0), `inplace` (the same with out == m), `batch` and `batch_inplace` (one step_batch of the BATCH
vectors, laid out as structure of arrays, printed one trajectory per row).

Compiling is the suite's largest cost, and many tests build the same program: `compile_cached` keeps each output in
a session directory under the digest of what made it (the compiler, its flags, and the contents of the sources
and of the headers beside them or in an -I directory), and an identical command later links that output.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from treeringc import render

WARNINGS = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
C_FLAGS = ["-std=c99", *WARNINGS]
CXX_FLAGS = ["-std=c++17", *WARNINGS]

C_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NM {P}_N_MOMENTS
#define NI {P}_N_INPUTS
#define NS {P}_N_STATES
#define NIB (NI > 0 ? NI : 1)
#define STEPS {steps}
#define BATCH {batch}
typedef {scalar} S;

static S x0[NS], m0[NM], u[STEPS * NIB], traj[(STEPS + 1) * NM], a[NM], b[NM];
static S bm[BATCH * NM], bu[BATCH * NIB], soa_m[BATCH * NM], soa_u[BATCH * NIB], soa_out[BATCH * NM];

static S read1(void)
{{
    double v;
    if (scanf("%lf", &v) != 1) {{
        fprintf(stderr, "driver: bad input\n");
        exit(2);
    }}
    return (S)v;
}}

static void read_into(S *v, size_t n)
{{
    size_t i;
    for (i = 0; i < n; ++i) v[i] = read1();
}}

/* aos: rows of `width`; soa: column j holds row j (n rows). */
static void transpose(const S *aos, S *soa, size_t width, size_t n)
{{
    size_t j, k;
    for (j = 0; j < n; ++j) {{
        for (k = 0; k < width; ++k) soa[k * n + j] = aos[j * width + k];
    }}
}}

static void row(const char *tag, const S *v, size_t n, size_t stride)
{{
    size_t i;
    printf("%s", tag);
    for (i = 0; i < n; ++i) {{
        printf(" %.17g", (double)v[i * stride]);
    }}
    printf("\n");
}}

int main(void)
{{
    size_t t, j, k;
    read_into(x0, NS);
    read_into(m0, NM);
    read_into(u, STEPS * NI);
    read_into(bm, BATCH * NM);
    read_into(bu, BATCH * NI);
    for (k = 0; k < NM; ++k) printf("names %s\n", {name}_moment_names[k]);
    {name}_initial_moments(x0, a);
    row("initial", a, NM, 1);
    {name}_propagate(m0, STEPS, NI ? u : NULL, traj);
    for (t = 0; t <= STEPS; ++t) row("propagate", traj + t * NM, NM, 1);
    for (k = 0; k < NM; ++k) a[k] = m0[k];
    for (t = 0; t < STEPS; ++t) {{
        {name}_step(a, NI ? u + t * NI : NULL, b);
        row("step", b, NM, 1);
        for (k = 0; k < NM; ++k) a[k] = b[k];
    }}
    for (k = 0; k < NM; ++k) a[k] = m0[k];
    for (t = 0; t < STEPS; ++t) {{
        {name}_step(a, NI ? u + t * NI : NULL, a);
        row("inplace", a, NM, 1);
    }}
    transpose(bm, soa_m, NM, BATCH);
    transpose(bu, soa_u, NI, BATCH);
    {name}_step_batch(BATCH, soa_m, NI ? soa_u : NULL, soa_out);
    for (j = 0; j < BATCH; ++j) row("batch", soa_out + j, NM, BATCH);
    {name}_step_batch(BATCH, soa_m, NI ? soa_u : NULL, soa_m);
    for (j = 0; j < BATCH; ++j) row("batch_inplace", soa_m + j, NM, BATCH);
    return 0;
}}
"""

# A minimal forward-mode dual number for the C++ drivers (str.format syntax, inside `namespace ad`): only
# +, -, * and cos/sin, so that a driver adding nothing to it checks that the code needs nothing else.
DUAL_CORE = r"""
struct Dual {{
    double v, d;
    Dual() : v(0.0), d(0.0) {{}}
    Dual(double value) : v(value), d(0.0) {{}}
    Dual(double value, double derivative) : v(value), d(derivative) {{}}
}};
inline Dual operator+(Dual a, Dual b) {{ return Dual(a.v + b.v, a.d + b.d); }}
inline Dual operator-(Dual a, Dual b) {{ return Dual(a.v - b.v, a.d - b.d); }}
inline Dual operator-(Dual a) {{ return Dual(-a.v, -a.d); }}
inline Dual operator*(Dual a, Dual b) {{ return Dual(a.v * b.v, a.d * b.v + a.v * b.d); }}
inline Dual cos(Dual a) {{ return Dual(std::cos(a.v), -std::sin(a.v) * a.d); }}
inline Dual sin(Dual a) {{ return Dual(std::sin(a.v), std::cos(a.v) * a.d); }}
"""

# What the run-time coefficients of the inputs may call (tan(delta), sqrt(v), v^1.5, ...), the division a
# log-normal closure's derived moments need and the comparisons of an approximate propagate's closure check:
# this harness's driver adds it only for such systems, so that the others still show they need
# nothing beyond DUAL_CORE (the other drivers add what their own code needs).
DUAL_RUNTIME = r"""// what run-time coefficients of the inputs may call (tan(delta), sqrt(v), v^1.5, ...)
inline Dual operator/(Dual a, Dual b) {{ return Dual(a.v / b.v, (a.d * b.v - a.v * b.d) / (b.v * b.v)); }}
inline bool operator<(Dual a, Dual b) {{ return a.v < b.v; }}
inline bool operator==(Dual a, Dual b) {{ return a.v == b.v && a.d == b.d; }}
inline Dual tan(Dual a) {{ double t = std::tan(a.v); return Dual(t, (1.0 + t * t) * a.d); }}
inline Dual atan(Dual a) {{ return Dual(std::atan(a.v), a.d / (1.0 + a.v * a.v)); }}
inline Dual atan2(Dual y, Dual x) {{
    double r = x.v * x.v + y.v * y.v;
    return Dual(std::atan2(y.v, x.v), (x.v * y.d - y.v * x.d) / r);
}}
inline Dual sqrt(Dual a) {{ double s = std::sqrt(a.v); return Dual(s, a.d / (2.0 * s)); }}
inline Dual exp(Dual a) {{ double e = std::exp(a.v); return Dual(e, e * a.d); }}
inline Dual expm1(Dual a) {{ return Dual(std::expm1(a.v), std::exp(a.v) * a.d); }}
inline Dual log(Dual a) {{ return Dual(std::log(a.v), a.d / a.v); }}
inline Dual log1p(Dual a) {{ return Dual(std::log1p(a.v), a.d / (1.0 + a.v)); }}
inline Dual tanh(Dual a) {{ double t = std::tanh(a.v); return Dual(t, (1.0 - t * t) * a.d); }}
inline Dual abs(Dual a) {{ return a.v < 0 ? -a : a; }}
inline Dual pow(Dual a, Dual b) {{ double p = std::pow(a.v, b.v); return Dual(p, b.v * std::pow(a.v, b.v - 1.0) * a.d); }}
inline Dual min(Dual a, Dual b) {{ return b < a ? b : a; }}
inline Dual max(Dual a, Dual b) {{ return a < b ? b : a; }}
"""

# The C++ driver runs the same protocol once per scalar type named on its command line. `ad::Dual` is a
# minimal forward-mode automatic-differentiation number: for it, the derivative part of x0[seed] is 1 and
# the driver prints the derivative parts of `propagate` as rows tagged `dpropagate`. Compiled with
# -DDRIVER_DOUBLE_ONLY it instantiates the double functions alone (prepare_cpp's warnings build).
CXX_DRIVER = r"""
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>
#include "{name}.hpp"

namespace ad {{
""" + DUAL_CORE + r"""{dual_runtime}inline double value(Dual a) {{ return a.v; }}
inline double derivative(Dual a) {{ return a.d; }}
}}  // namespace ad

inline double value(double a) {{ return a; }}
inline double value(float a) {{ return a; }}
inline double value(long double a) {{ return static_cast<double>(a); }}

namespace P = {name};
constexpr std::size_t NM = P::kNumMoments, NI = P::kNumInputs, NS = P::kNumStates;
constexpr std::size_t STEPS = {steps}, BATCH = {batch}, SEED = {seed};
static std::vector<double> input;

template <class S>
static void row(const char *tag, const S *v, std::size_t n, std::size_t stride)
{{
    std::printf("%s", tag);
    for (std::size_t i = 0; i < n; ++i) std::printf(" %.17g", value(v[i * stride]));
    std::printf("\n");
}}

#ifndef DRIVER_DOUBLE_ONLY
static void drow(const char *tag, const ad::Dual *v, std::size_t n)
{{
    std::printf("%s", tag);
    for (std::size_t i = 0; i < n; ++i) std::printf(" %.17g", ad::derivative(v[i]));
    std::printf("\n");
}}
#endif
template <class S>
static void drow(const char *, const S *, std::size_t) {{}}

template <class S>
static S seeded(double v) {{ return S(v); }}
#ifndef DRIVER_DOUBLE_ONLY
template <>
ad::Dual seeded<ad::Dual>(double v) {{ return ad::Dual(v, 1.0); }}
#endif

/* aos: BATCH rows of `width`; soa: column j holds row j. */
template <class S>
static void transpose(const std::vector<S> &aos, std::vector<S> &soa, std::size_t width)
{{
    for (std::size_t j = 0; j < BATCH; ++j) {{
        for (std::size_t k = 0; k < width; ++k) soa[k * BATCH + j] = aos[j * width + k];
    }}
}}

template <class S>
static void run(bool dual)
{{
    std::size_t at = 0;
    auto take = [&](std::vector<S> &v, std::size_t n) {{
        v.resize(n > 0 ? n : 1);
        for (std::size_t i = 0; i < n; ++i) v[i] = S(input.at(at++));
    }};
    std::vector<S> x0, m0, u, bm, bu;
    take(x0, NS);
    take(m0, NM);
    take(u, STEPS * NI);
    take(bm, BATCH * NM);
    take(bu, BATCH * NI);
    const S *inputs = NI ? u.data() : nullptr;
    std::vector<S> a(NM), b(NM), traj((STEPS + 1) * NM);
    for (std::size_t k = 0; k < NM; ++k) std::printf("names %s\n", P::kMomentNames[k]);
    if (dual) x0[SEED] = seeded<S>(value(x0[SEED]));
    P::initial_moments(x0.data(), a.data());
    row("initial", a.data(), NM, 1);
    if (dual) {{
        P::propagate(a.data(), STEPS, inputs, traj.data());
        for (std::size_t t = 0; t <= STEPS; ++t) drow("dpropagate", traj.data() + t * NM, NM);
    }}
    P::propagate(m0.data(), STEPS, NI ? u.data() : nullptr, traj.data());
    for (std::size_t t = 0; t <= STEPS; ++t) row("propagate", traj.data() + t * NM, NM, 1);
    a = m0;
    for (std::size_t t = 0; t < STEPS; ++t) {{
        P::step(a.data(), NI ? u.data() + t * NI : nullptr, b.data());
        row("step", b.data(), NM, 1);
        a = b;
    }}
    a = m0;
    for (std::size_t t = 0; t < STEPS; ++t) {{
        P::step(a.data(), NI ? u.data() + t * NI : nullptr, a.data());
        row("inplace", a.data(), NM, 1);
    }}
    std::vector<S> sm(BATCH * NM), su(BATCH * (NI ? NI : 1)), so(BATCH * NM);
    transpose(bm, sm, NM);
    transpose(bu, su, NI);
    P::step_batch(BATCH, sm.data(), NI ? su.data() : nullptr, so.data());
    for (std::size_t j = 0; j < BATCH; ++j) row("batch", so.data() + j, NM, BATCH);
    P::step_batch(BATCH, sm.data(), NI ? su.data() : nullptr, sm.data());
    for (std::size_t j = 0; j < BATCH; ++j) row("batch_inplace", sm.data() + j, NM, BATCH);
}}

int main(int argc, char **argv)
{{
    double v;
    while (std::scanf("%lf", &v) == 1) input.push_back(v);
    const char *scalar = argc > 1 ? argv[1] : "double";
    if (!std::strcmp(scalar, "double")) run<double>(false);
#ifndef DRIVER_DOUBLE_ONLY
    else if (!std::strcmp(scalar, "float")) run<float>(false);
    else if (!std::strcmp(scalar, "long")) run<long double>(false);
    else if (!std::strcmp(scalar, "dual")) run<ad::Dual>(true);
#endif
    else return 2;
    return 0;
}}
"""


@dataclass(frozen=True)
class Problem:
    """Inputs of one driver run, and how to pass them."""

    x0: np.ndarray
    m0: np.ndarray
    u: np.ndarray           # (steps, n_inputs)
    batch_m: np.ndarray     # (batch, n_moments)
    batch_u: np.ndarray     # (batch, n_inputs)
    seed: int = 0           # state differentiated in the C++ dual run

    @property
    def steps(self) -> int:
        return self.u.shape[0]

    @property
    def batch(self) -> int:
        return self.batch_m.shape[0]

    def stdin(self) -> str:
        values = np.concatenate([a.ravel() for a in (self.x0, self.m0, self.u, self.batch_m, self.batch_u)])
        return " ".join(repr(float(v)) for v in values) + "\n"


def compiler(kind: str) -> Optional[str]:
    return shutil.which(kind)


def write_generated(system, language: str, directory: Path, precision: str = "double") -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for generated in render(system, language, precision=precision):
        (directory / generated.name).write_text(generated.content, encoding="utf-8")


def prepare_c(system, problem: Problem, directory: Path, cc: str, precision: str = "double",
              extra: Sequence[str] = ("-O2",)) -> List[str]:
    """Write the C target and its driver into `directory`; the command that builds `directory/driver`."""
    write_generated(system, "c", directory, precision)
    scalar = "float" if precision == "float" else "double"
    driver = directory / "driver.c"
    driver.write_text(encoding="utf-8", data=C_DRIVER.format(name=system.name, P=system.name.upper(), steps=problem.steps,
                                      batch=problem.batch, scalar=scalar))
    return [cc, *C_FLAGS, *extra, "-I", str(directory), str(directory / f"{system.name}.c"), str(driver),
            "-o", str(directory / "driver"), "-lm"]


# The C++ driver's default builds. g++ spends most of a large driver's -O2 compile optimising the four
# scalar instantiations (CPU, g++ 12: the raw bicycle, a 154 KB header, 17.7 s at -O2, 4.1 s at -O0, 2.8 s
# for the double functions alone at -O2), while the tests compare each scalar's numbers with tolerances, or
# rows of one program with each other: the same at -O0 (x86-64 SSE2 doubles and floats, x87 long doubles,
# no -ffast-math, no FMA contraction under -std=c++17). So above SPLIT_ABOVE bytes of generated header the
# program the tests run is built at -O0 under the warning flags (every front-end warning of every
# instantiation), and the same driver's double instantiation once more at -O2 (-c, not run) for the
# warnings only the optimiser finds (-Wmaybe-uninitialized, -Warray-bounds, ...): every generated file is
# still compiled at -O2 under -Werror by each compiler. Below it one -O2 build costs less than the two
# (g++ CPU: dubins, 19 KB, 2.2 s against 1.5 + 1.1 s; test_c_table's central angle car, 40 KB, 5.3 s
# against 2.2 + 1.4 s, clang++ 6.1 s against 1.5 + 1.6 s; the central car SDE, 65 KB, 4.5 s against
# 1.9 + 1.4 s).
# clang++ is the exception: its warnings come from its front end and its analyses of the source, not from its
# optimiser, so -O0 and -O2 give the same ones (clang++ 14: none of g++'s -O2-only -Warray-bounds or
# -Waggressive-loop-optimizations on an out-of-bounds loop, the same three warnings at both levels), and its
# program is built at RUN_LEVEL alone, whatever the size (clang++ CPU, test_c_table: the linear chain with
# blocks, 8.3 s at -O0 and 12.2 s more for the -O2 check; dubins 2.4 s at -O2). Every generated header is
# still compiled at -O2 under -Werror by g++.
SPLIT_ABOVE = 32_000
ONE_LEVEL = ("-O2",)
RUN_LEVEL = ("-O0",)
CHECK_LEVEL = ("-O2", "-DDRIVER_DOUBLE_ONLY", "-c")


def warns_only_from_its_front_end(compiler: str) -> bool:
    return "clang" in Path(compiler).name


def prepare_cpp(system, problem: Problem, directory: Path, cxx: str,
                extra: Optional[Sequence[str]] = None) -> List[List[str]]:
    """Write the C++ target and its driver into `directory`; the commands that build `directory/driver`
    (with `extra` when given; else at ONE_LEVEL, or above SPLIT_ABOVE at RUN_LEVEL with the -O2 warnings
    build of CHECK_LEVEL beside it; clang++ at RUN_LEVEL): `submit` takes the list."""
    write_generated(system, "cpp", directory)
    driver = directory / "driver.cpp"
    dual_runtime = DUAL_RUNTIME.format() if system.computed_atoms or system.approximate else ""
    driver.write_text(encoding="utf-8", data=CXX_DRIVER.format(dual_runtime=dual_runtime, name=system.name, steps=problem.steps, batch=problem.batch,
                                        seed=problem.seed))
    def command(flags, output):
        return [cxx, *CXX_FLAGS, *flags, "-I", str(directory), str(driver), "-o", str(directory / output)]
    if extra is not None:
        return [command(extra, "driver")]
    if warns_only_from_its_front_end(cxx):
        return [command(RUN_LEVEL, "driver")]
    if sum(header.stat().st_size for header in directory.glob("*.hpp")) <= SPLIT_ABOVE:
        return [command(ONE_LEVEL, "driver")]
    return [command(RUN_LEVEL, "driver"), command(CHECK_LEVEL, "driver_check.o")]


def build_c(system, problem: Problem, directory: Path, cc: str, precision: str = "double",
            extra: Sequence[str] = ("-O2",)) -> Path:
    return submit(prepare_c(system, problem, directory, cc, precision, extra)).result()


def build_cpp(system, problem: Problem, directory: Path, cxx: str, extra: Optional[Sequence[str]] = None) -> Path:
    return submit(prepare_cpp(system, problem, directory, cxx, extra)).result()


# Where compiled outputs are kept, one file per digest; conftest points it into pytest's session directory.
CACHE: Optional[Path] = None
HEADER_SUFFIXES = (".h", ".hpp")
# Compilers run beside the tests, one per core: a module can submit all its builds at its start and run its
# first tests while the others compile (the builds are subprocesses, so threads suffice).
_POOL: Optional[ThreadPoolExecutor] = None
_BUILDS: Dict[str, Future] = {}    # digest -> the build that makes CACHE / digest
_LOCK = threading.Lock()


def _cache() -> Path:
    global CACHE
    if CACHE is None:
        CACHE = Path(tempfile.mkdtemp(prefix="treeringc-compiled-"))
    return CACHE


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="compile")
    return _POOL


def _digest_of(command: Sequence[object], cwd: Optional[Path]) -> Tuple[str, Path]:
    """The digest of what a compiler command's output depends on, and the output's path: each file argument
    counts by its contents (not its path, which differs between tests), and so does every header in the
    folders the sources sit in or that -I names. The output path is left out."""
    digest = hashlib.sha256()
    base = Path(cwd) if cwd is not None else Path.cwd()
    args = [str(a) for a in command]
    folders: List[Path] = []
    output = None
    k = 0
    while k < len(args):
        arg = args[k]
        if arg in ("-o", "-I"):
            if arg == "-o":
                output = base / args[k + 1]
            else:
                folders.append(base / args[k + 1])
                digest.update(b"-I\0")
            k += 2
            continue
        path = base / arg
        if k > 0 and not arg.startswith("-") and path.is_file():
            digest.update(b"file\0" + hashlib.sha256(path.read_bytes()).digest())
            folders.append(path.parent)
        else:
            digest.update(arg.encode() + b"\0")
        k += 1
    assert output is not None, f"no -o in {args}"
    for folder in folders:
        for header in sorted(folder.iterdir()):
            if header.suffix in HEADER_SUFFIXES and header.is_file():
                digest.update(header.name.encode() + b"\0" + hashlib.sha256(header.read_bytes()).digest())
    return digest.hexdigest(), output


def _build(command: List[str], cwd: Optional[Path], kept: Path) -> None:
    """Compile into `kept` unless another process (an xdist worker sharing CACHE) made it: each output is
    built under an exclusive lock on its own lock file, and appears by an atomic rename, so a process that
    finds it finds it whole."""
    if kept.exists():
        return
    with open(kept.with_name(kept.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if kept.exists():   # built by another worker while this one waited
            return
        at = command.index("-o")
        building = kept.with_name(f"{kept.name}.{os.getpid()}.part")
        result = subprocess.run(command[:at + 1] + [str(building)] + command[at + 2:], capture_output=True,
                                text=True, cwd=cwd)
        if result.returncode != 0:
            raise AssertionError(f"compilation failed: {' '.join(command)}\n{result.stdout}{result.stderr}")
        os.replace(building, kept)


@dataclass(frozen=True)
class Pending:
    """A submitted compile: `result()` waits for it (and for the builds that check the same sources, whose
    failure is the test's) and puts its output at the path the command named."""

    build: Future
    kept: Path
    target: Path
    checks: Tuple[Future, ...] = ()

    def result(self) -> Path:
        self.build.result()
        for check in self.checks:
            check.result()
        if self.target.exists() or self.target.is_symlink():
            self.target.unlink()
        try:
            os.link(self.kept, self.target)
        except OSError:
            shutil.copy2(self.kept, self.target)
        return self.target


def submit(command: Sequence[object], cwd: Optional[Path] = None) -> Pending:
    """Start a compiler command that writes one output (-o), after its inputs are written; a command
    identical to one submitted before in this session (same compiler, flags and input contents) shares that
    build. A list of commands (prepare_cpp's) builds the first one's output, the others checking the same
    sources. A failure raises AssertionError, with the compiler's messages, from `result()`."""
    if command and not isinstance(command[0], (str, os.PathLike)):
        first, *others = command
        return replace(submit(first, cwd), checks=tuple(submit(other, cwd).build for other in others))
    key, target = _digest_of(command, cwd)
    kept = _cache() / key
    with _LOCK:
        build = _BUILDS.get(key)
        if build is None:
            build = _BUILDS[key] = _pool().submit(_build, [str(a) for a in command], cwd, kept)
    return Pending(build, kept, target)


def shutdown() -> None:
    """Drop the builds not started yet and wait for those running (the end of the session)."""
    global _POOL
    if _POOL is not None:
        _POOL.shutdown(wait=True, cancel_futures=True)
        _POOL = None
    _BUILDS.clear()


def compile_cached(command: Sequence[object], cwd: Optional[Path] = None) -> Path:
    """Run a compiler command (see `submit`) and wait for it; the path of its output."""
    return submit(command, cwd).result()


def _run(command: List[str]) -> None:
    compile_cached(command)


def run(executable: Path, problem: Problem, *args: str) -> Dict[str, object]:
    result = subprocess.run([str(executable), *args], input=problem.stdin(), capture_output=True, text=True,
                            timeout=60)
    if result.returncode != 0:
        raise AssertionError(f"{executable} {' '.join(args)} failed ({result.returncode}):\n{result.stderr}")
    rows: Dict[str, list] = {}
    for line in result.stdout.splitlines():
        tag, _, rest = line.partition(" ")
        rows.setdefault(tag, []).append(rest if tag == "names" else [float(v) for v in rest.split()])
    out: Dict[str, object] = {tag: (values if tag == "names" else np.array(values)) for tag, values in rows.items()}
    out["stderr"] = result.stderr
    return out
