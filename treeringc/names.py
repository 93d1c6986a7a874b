"""Rules for user-chosen names, so that they can never clash with generated code in any target language."""
from __future__ import annotations

import builtins
import keyword
import re
import sys

from .errors import Location, SpecError

MAX_NAME_LENGTH = 32
_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_SPEC_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")

C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int long
register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Bool _Complex _Imaginary _Alignas _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local
""".split())
CPP_KEYWORDS = frozenset("""
alignas alignof and and_eq asm bitand bitor bool catch char8_t char16_t char32_t class compl concept consteval
constexpr constinit const_cast co_await co_return co_yield decltype delete dynamic_cast explicit export false
friend mutable namespace new noexcept not not_eq nullptr operator or or_eq private protected public
reinterpret_cast requires static_assert static_cast template this thread_local throw true try typeid typename
using virtual wchar_t xor xor_eq final override std
""".split())
LIBC_NAMES = frozenset("""
acos acosh asin asinh atan atan2 atanh cbrt ceil copysign cos cosh erf erfc exp exp2 expm1 fabs fdim floor fma
fmax fmin fmod frexp hypot ilogb ldexp lgamma llrint llround log log10 log1p log2 logb lrint lround modf nan
nearbyint nextafter nexttoward pow remainder remquo rint round scalbln scalbn sin sinh sqrt tan tanh tgamma
trunc j0 j1 jn y0 y1 yn errno NULL EOF M_PI M_E M_SQRT2 HUGE_VAL INFINITY NAN assert abort exit free malloc
calloc realloc memcpy memset printf size_t main signal stdin stdout stderr time clock div labs abs
FILE isnan isinf isfinite signbit fpclassify
""".split())
PYTHON_NAMES = frozenset(dir(builtins)) | frozenset(keyword.kwlist) | frozenset(getattr(keyword, "softkwlist", []))
# User names only reach generated code inside string literals; these are the module-level names of the
# generated Python that a state-named keyword argument must not shadow.
GENERATED_NAMES = frozenset("np numpy math".split())
# The spec's name names the output files: `{name}.py` must not shadow a module the generated code (or its
# user) imports, and `{name}.h` must not shadow a standard C header.
C_HEADERS = frozenset("""
assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign stdarg
stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar wchar wctype
""".split())
PYTHON_MODULES = frozenset(getattr(sys, "stdlib_module_names", ())) | frozenset(
    "numpy scipy sympy treeringc pytest hypothesis yaml jinja2 click mpmath matplotlib conftest".split())
RESERVED = C_KEYWORDS | CPP_KEYWORDS | LIBC_NAMES | PYTHON_NAMES | GENERATED_NAMES


def reserved_reason(name: str) -> str | None:
    if name in C_KEYWORDS or name in CPP_KEYWORDS:
        return "a C or C++ keyword"
    if name in PYTHON_NAMES:
        return "a Python keyword or builtin"
    if name in LIBC_NAMES:
        return "a C library or math.h name"
    if name in GENERATED_NAMES:
        return "a name the generated code uses"
    if name.startswith("_") or "__" in name:
        return "reserved (leading or double underscores)"
    return None


def check_identifier(name: str, location: Location, what: str) -> None:
    if not _IDENTIFIER.match(name):
        raise SpecError(location, f"{what} name '{name}' is not an ASCII identifier [A-Za-z][A-Za-z0-9_]*")
    if len(name) > MAX_NAME_LENGTH:
        raise SpecError(location, f"{what} name '{name}' is longer than {MAX_NAME_LENGTH} characters")
    reason = reserved_reason(name)
    if reason:
        raise SpecError(location, f"{what} name '{name}' is {reason}", "choose another name")


def check_spec_name(name: str, location: Location) -> None:
    if not _SPEC_NAME.match(name):
        raise SpecError(location, f"spec name '{name}' must be a lower-case identifier [a-z][a-z0-9_]*",
                        "it prefixes generated symbols and names the output files")
    check_identifier(name, location, "spec")
    if name in PYTHON_MODULES:
        raise SpecError(location, f"spec name '{name}' is the name of a Python module",
                        f"the generated {name}.py would shadow it; choose another name")
    if name in C_HEADERS:
        raise SpecError(location, f"spec name '{name}' is the name of a standard C header",
                        f"the generated {name}.h would shadow <{name}.h>; choose another name")
