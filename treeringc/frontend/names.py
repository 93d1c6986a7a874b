"""Rules for user-chosen names: reserve only what can clash, and say why.

State, input, disturbance and constant names reach generated code only inside string literals and comments
(every local, parameter and function of the generated Python, C and C++ is named by index or fixed: m3, a0,
s1, step), and constants are substituted at compile time, so C, C++ and math.h names (`y1`, `time`, `len`,
`lambda`) are free to use. What is reserved, with its reason (`reserved_reason`):
- `cos`, `sin`, `pi`: the expression grammar's own names;
- for states, Python's hard keywords and the start functions' own keyword arguments (`states`, `params`): `initial_moments(NAME=value)` takes states as keyword arguments;
- names with leading or double underscores (C and C++ reserve them; kept so names stay portable).
The spec's `name` *is* an identifier in every target (the C prefix, the C++ namespace, the Python module
name, the header file names), so it is checked against every keyword, builtin and library name
(`check_spec_name`). tests/test_names_build.py builds every target for names drawn from C, C++, Python and
math.h that these rules accept.
"""
from __future__ import annotations

import builtins
import keyword
import re

from ._cxx_globals import CXX_GLOBAL_NAMES
from ..errors import Location, SpecError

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
# Python's keywords, soft keywords and builtins (3.11, plus `type` and PythonFinalizationError of later
# versions), written out so that the rule and the JSON Schema are the same on every Python version; the
# running interpreter's own lists are added, so no version can accept a name its Python reserves.
PYTHON_NAMES_FIXED = frozenset("""
ArithmeticError AssertionError AttributeError BaseException BaseExceptionGroup BlockingIOError BrokenPipeError
BufferError BytesWarning ChildProcessError ConnectionAbortedError ConnectionError ConnectionRefusedError
ConnectionResetError DeprecationWarning EOFError Ellipsis EncodingWarning EnvironmentError Exception
ExceptionGroup False FileExistsError FileNotFoundError FloatingPointError FutureWarning GeneratorExit IOError
ImportError ImportWarning IndentationError IndexError InterruptedError IsADirectoryError KeyError
KeyboardInterrupt LookupError MemoryError ModuleNotFoundError NameError None NotADirectoryError NotImplemented
NotImplementedError OSError OverflowError PendingDeprecationWarning PermissionError ProcessLookupError
PythonFinalizationError RecursionError ReferenceError ResourceWarning RuntimeError RuntimeWarning
StopAsyncIteration StopIteration SyntaxError SyntaxWarning SystemError SystemExit TabError TimeoutError True
TypeError UnboundLocalError UnicodeDecodeError UnicodeEncodeError UnicodeError UnicodeTranslateError
UnicodeWarning UserWarning ValueError Warning ZeroDivisionError abs aiter all and anext any as ascii assert
async await bin bool break breakpoint bytearray bytes callable case chr class classmethod compile complex
continue copyright credits def del delattr dict dir divmod elif else enumerate eval except exec exit filter
finally float for format from frozenset getattr global globals hasattr hash help hex id if import in input int
is isinstance issubclass iter lambda len license list locals map match max memoryview min next nonlocal not
object oct open or ord pass pow print property quit raise range repr return reversed round set setattr slice
sorted staticmethod str sum super try tuple type vars while with yield zip
""".split())
PYTHON_NAMES = PYTHON_NAMES_FIXED | frozenset(
    n for n in dir(builtins) + keyword.kwlist + list(getattr(keyword, "softkwlist", ())) if not n.startswith("_"))
# User names only reach generated code inside string literals; these are the module-level names of the
# generated Python that a state-named keyword argument must not shadow.
GENERATED_NAMES = frozenset("np numpy math".split())
# The spec's name names the output files: `{name}.py` must not shadow a module the generated code (or its
# user) imports, and `{name}.h` must not shadow a standard C header.
C_HEADERS = frozenset("""
assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign stdarg
stdatomic stdbit stdbool stdckdint stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar
wchar wctype
""".split())
# POSIX headers without a directory: with -Igen, `#include <unistd.h>` anywhere in a build would find the
# generated unistd.h first.
POSIX_HEADERS = frozenset("""
aio cpio dirent dlfcn fcntl fmtmsg fnmatch ftw glob grp iconv langinfo libgen monetary mqueue ndbm netdb
nl_types poll pthread pwd regex sched search semaphore spawn strings stropts syslog tar termios trace ulimit
unistd utime utmpx wordexp alloca malloc memory features endian byteswap
""".split())
# Macros that compilers predefine without an underscore in their default (GNU) modes on some platform:
# `namespace linux` reads `namespace 1` under g++.
PREDEFINED_MACROS = frozenset("""
linux unix i386 i486 i586 i686 sun sparc mips vax hppa hp9000 m68k mc68000 ppc powerpc alpha sgi
""".split())
# Python 3.11's sys.stdlib_module_names without private modules, written out so that the rule (and the JSON
# Schema that states it) is the same on every Python version.
STDLIB_MODULES = frozenset("""
abc aifc antigravity argparse array ast asynchat asyncio asyncore atexit audioop base64 bdb binascii bisect
builtins bz2 cProfile calendar cgi cgitb chunk cmath cmd code codecs codeop collections colorsys compileall
concurrent configparser contextlib contextvars copy copyreg crypt csv ctypes curses dataclasses datetime dbm
decimal difflib dis distutils doctest email encodings ensurepip enum errno faulthandler fcntl filecmp
fileinput fnmatch fractions ftplib functools gc genericpath getopt getpass gettext glob graphlib grp gzip
hashlib heapq hmac html http idlelib imaplib imghdr imp importlib inspect io ipaddress itertools json keyword
lib2to3 linecache locale logging lzma mailbox mailcap marshal math mimetypes mmap modulefinder msilib msvcrt
multiprocessing netrc nis nntplib nt ntpath nturl2path numbers opcode operator optparse os ossaudiodev pathlib
pdb pickle pickletools pipes pkgutil platform plistlib poplib posix posixpath pprint profile pstats pty pwd
py_compile pyclbr pydoc pydoc_data pyexpat queue quopri random re readline reprlib resource rlcompleter runpy
sched secrets select selectors shelve shlex shutil signal site smtpd smtplib sndhdr socket socketserver spwd
sqlite3 sre_compile sre_constants sre_parse ssl stat statistics string stringprep struct subprocess sunau
symtable sys sysconfig syslog tabnanny tarfile telnetlib tempfile termios textwrap this threading time timeit
tkinter token tokenize tomllib trace traceback tracemalloc tty turtle turtledemo types typing unicodedata
unittest urllib uu uuid venv warnings wave weakref webbrowser winreg winsound wsgiref xdrlib xml xmlrpc zipapp
zipfile zipimport zlib zoneinfo
""".split())
PYTHON_MODULES = STDLIB_MODULES | frozenset(
    "numpy scipy sympy treeringc pytest hypothesis yaml jinja2 click mpmath matplotlib conftest".split())
# The names of the expression grammar (treeringc/expr.py): a constant `pi` or a state `cos` could not be read.
GRAMMAR_NAMES = frozenset(("cos", "sin", "pi"))
# Python's hard keywords (3.11; soft keywords such as `match` work as keyword arguments).
PYTHON_KEYWORDS = frozenset("""
False None True and as assert async await break class continue def del elif else except finally for from
global if import in is lambda nonlocal not or pass raise return try while with yield
""".split()) | frozenset(keyword.kwlist)
# The generated Python and JAX modules take states as keyword arguments beside these keyword arguments of
# their own (initial_moments(*, params=None, **point), initial_moments_gaussian(mean, cov, /, states=None, *,
# params=None, **point)): a state of one of these names could not be passed. (`mean` and `cov` are
# positional-only, so states may take those names.)
START_KEYWORDS = frozenset(("states", "params"))
STATE_RESERVED = GRAMMAR_NAMES | PYTHON_KEYWORDS | START_KEYWORDS
# Spec names are identifiers in generated code: everything below is reserved for them.
RESERVED = C_KEYWORDS | CPP_KEYWORDS | LIBC_NAMES | PYTHON_NAMES | GENERATED_NAMES
# What the JSON Schema states: independent of the running Python (equal to RESERVED on 3.11 to 3.13).
RESERVED_FIXED = C_KEYWORDS | CPP_KEYWORDS | LIBC_NAMES | PYTHON_NAMES_FIXED | GENERATED_NAMES


def reserved_reason(name: str, what: str = "state") -> str | None:
    """Why the user name `name` (of a state, input, disturbance or constant: `what`) is reserved, or None."""
    if name in GRAMMAR_NAMES:
        return "a function or constant of the expression grammar"
    if what == "state" and name in PYTHON_KEYWORDS:
        return "a Python keyword (initial_moments(NAME=...) of the generated module takes states as keywords)"
    if what == "state" and name in START_KEYWORDS:
        return ("a keyword argument of the generated initial_moments / initial_moments_gaussian, which also take "
                "states as keywords")
    if name.startswith("_") or "__" in name:
        return "reserved (leading or double underscores)"
    return None


def _spec_reason(name: str) -> str | None:
    """Why a spec name is reserved: it is an identifier in every target."""
    if name in C_KEYWORDS or name in CPP_KEYWORDS:
        return "a C or C++ keyword"
    if name in PYTHON_NAMES:
        return "a Python keyword or builtin"
    if name in LIBC_NAMES:
        return "a C library or math.h name"
    if name in GENERATED_NAMES:
        return "a name the generated code uses"
    return reserved_reason(name, "spec")


def _check_form(name: str, location: Location, what: str) -> None:
    if not _IDENTIFIER.match(name):
        raise SpecError(location, f"{what} name '{name}' is not an ASCII identifier [A-Za-z][A-Za-z0-9_]*")
    if len(name) > MAX_NAME_LENGTH:
        raise SpecError(location, f"{what} name '{name}' is longer than {MAX_NAME_LENGTH} characters")


def check_identifier(name: str, location: Location, what: str) -> None:
    _check_form(name, location, what)
    reason = reserved_reason(name, what)
    if reason:
        raise SpecError(location, f"{what} name '{name}' is {reason}", "choose another name")


def check_spec_name(name: str, location: Location) -> None:
    if not _SPEC_NAME.match(name):
        raise SpecError(location, f"spec name '{name}' must be a lower-case identifier [a-z][a-z0-9_]*",
                        "it prefixes generated symbols and names the output files")
    _check_form(name, location, "spec")
    reason = _spec_reason(name)
    if reason:
        raise SpecError(location, f"spec name '{name}' is {reason}", "it names generated symbols and files; "
                        "choose another name")
    if name in PYTHON_MODULES:
        raise SpecError(location, f"spec name '{name}' is the name of a Python module",
                        f"the generated {name}.py would shadow it; choose another name")
    if name in C_HEADERS or name in POSIX_HEADERS:
        raise SpecError(location, f"spec name '{name}' is the name of a standard C or POSIX header",
                        f"the generated {name}.h would shadow <{name}.h>; choose another name")
    if name in PREDEFINED_MACROS:
        raise SpecError(location, f"spec name '{name}' is a macro that C and C++ compilers predefine",
                        f"the C++ header's `namespace {name}` would not compile; choose another name")
    if name in CXX_GLOBAL_NAMES:
        raise SpecError(location, f"spec name '{name}' is declared at global scope by <cmath> or <cstddef>",
                        f"the C++ header's `namespace {name}` would clash with it; choose another name")
