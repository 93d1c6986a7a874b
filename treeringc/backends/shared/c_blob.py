"""Large constant tables of the C and C++ backends as bytes in string literals.

gcc's cost for a table is per initialiser element: the order-8 central car's step, batch and conversion tables,
several million numbers, took gcc -O2 96 s of CPU and 2.1 GiB. The same numbers as the bytes of string literals
cost it a fraction of that (bench/bench_gcc.py). Past BLOB_ABOVE elements an array is therefore emitted as its
little-endian bytes:

    static const unsigned char NAME[N + 1] = "..." "...";   (C++: inline constexpr)

one literal, concatenated from lines of LINE_BYTES bytes. It is longer than the 4095 characters C99 guarantees
(-pedantic's overlength-strings check, switched off around each table for gcc and clang, which read any length).
Rows of a 2-D array, each literal within the limit, would be strictly conforming, but gcc 12 takes 3.6x longer on
the order-8 central car's rows of exactly 4000 bytes (no terminating null, so that the bytes are contiguous: 27 s
against 7.5 s), and rows with their nulls leave a gap every row that each read would have to skip.

Each element is read where the numeric array was indexed, by a loader: one memcpy where the compiler says the host
is little-endian, else the bytes assembled by shifts (floating values' bits then copied into the scalar). So there is no decoding step: the functions stay free of run-time initialisation and
thread-safe, and every value read is bit-identical to the numeric initialiser's. Bytes are spelled as themselves
when printable (but for ", \\ and ?, which could start a trigraph) and as the shortest octal escape otherwise (three
digits before a digit).

`Table` is one array, numeric or bytes: the templates declare it and read it through its methods, and a numeric
one spells exactly the text the templates wrote before (small files are unchanged).
"""
from __future__ import annotations

import re
from fractions import Fraction
from typing import Dict, List, Optional, Sequence

# Arrays of more elements than this are emitted as bytes. `bench/bench_gcc.py --blob-sweep` (gcc 12 -O2, one loop
# over n doubles and n indices, load 3-6): 16,000 elements 0.12 s numeric against 0.05 s as bytes, 64,000 0.69
# against 0.12, 256,000 2.32 against 0.31; below this a table saves under 0.1 s, and numeric tables keep the
# specs' generated files as they were. A module constant so that tests can force it.
BLOB_ABOVE = 20000
# bytes per source line of a byte table (adjacent literals, concatenated into one)
LINE_BYTES = 4000
NUMBERS_PER_LINE = 16

# kind -> (bytes, C type of a loaded value, C++ type)
KINDS = {"f64": (8, "double", "double"), "f32": (4, "float", "float"),
         "u8": (1, "unsigned", "unsigned"), "u16": (2, "unsigned", "unsigned"),
         "u32": (4, "uint_least32_t", "std::uint_least32_t")}


def _escapes() -> Dict[int, str]:
    table = {}
    for byte in range(256):
        char = chr(byte)
        printable = 0x20 <= byte < 0x7F and char not in '"\\?'
        # escaped bytes end with \x01, a mark that never stands for itself (0x01 is escaped): pad_octal finds them
        table[byte] = char if printable else f"\\{byte:o}\x01"
    return table


ESCAPES = _escapes()
SHORT_BEFORE_DIGIT = re.compile("\\\\([0-7]{1,2})\x01(?=[0-7])")


def literal_text(data: bytes) -> str:
    """The inside of a string literal whose characters are `data`'s bytes."""
    text = data.decode("latin-1").translate(ESCAPES)
    text = SHORT_BEFORE_DIGIT.sub(lambda match: "\\" + match.group(1).zfill(3), text)
    return text.replace("\x01", "")


def float32_bits(text: str) -> int:
    """The float32 a C compiler makes of the decimal literal `text` (correctly rounded, ties to even), as bits."""
    import struct
    value = Fraction(text)
    near = struct.unpack("<I", struct.pack("<f", float(value)))[0]   # within an ulp of the answer

    def exact(bits: int) -> Fraction:
        return Fraction(struct.unpack("<f", struct.pack("<I", bits))[0])

    candidates = [b for b in (near - 1, near, near + 1) if 0 <= b < 0x7F800000 or 0x80000000 <= b < 0xFF800000]
    return min(candidates, key=lambda b: (abs(exact(b) - value), b & 1))


def encode(values: Sequence[str], kind: str) -> bytes:
    """The little-endian bytes of `values` (C literals: decimal integers, doubles, floats with an f suffix)."""
    import struct
    if kind == "f64":
        return struct.pack(f"<{len(values)}d", *map(float, values))
    if kind == "f32":
        return struct.pack(f"<{len(values)}I", *(float32_bits(v[:-1] if v.endswith("f") else v) for v in values))
    return struct.pack(f"<{len(values)}{ {'u8': 'B', 'u16': 'H', 'u32': 'I'}[kind]}", *map(int, values))


def index_kind(values: Sequence[str]) -> str:
    largest = max(map(int, values), default=0)
    return "u8" if largest <= 0xFF else "u16" if largest <= 0xFFFF else "u32"


# Around each byte table: its literal passes the 4095 characters C99 guarantees (and the 65,536 clang checks in
# C++), which -pedantic reports; gcc and clang read any length, and this keeps them quiet.
QUIET = ('#if defined(__GNUC__)\n#pragma GCC diagnostic push\n#pragma GCC diagnostic ignored "-Woverlength-strings"\n'
         '#endif\n')
LOUD = "#if defined(__GNUC__)\n#pragma GCC diagnostic pop\n#endif"


class Table:
    """One constant array: `values` (C literal texts) of type `ctype` named `name`, `size` its length as the
    declaration spells it; `loader` the prefix of the loader functions' names."""

    def __init__(self, name: str, ctype: str, size, values: Sequence[str], loader: str):
        self.name, self.ctype, self.size, self.loader = name, ctype, size, loader
        self.values = values
        self.blob = len(values) > BLOB_ABOVE
        floating = ctype in ("double", "float")
        self.kind = ({"double": "f64", "float": "f32"}[ctype] if floating else index_kind(values)) if self.blob else ""
        self.width = KINDS[self.kind][0] if self.blob else 1

    def declaration(self, declare: str) -> str:
        """The array's definition (`declare`: "static const" or "inline constexpr"), without a final newline."""
        if not self.blob:
            lines = [", ".join(self.values[k:k + NUMBERS_PER_LINE]) for k in range(0, len(self.values), NUMBERS_PER_LINE)]
            return f"{declare} {self.ctype} {self.name}[{self.size}] = {{\n" + "".join(
                f"    {line},\n" for line in lines) + "};"
        data = encode(self.values, self.kind)
        if isinstance(self.size, int):   # a declared size past the values: zeros, as a short initialiser gives
            data += bytes(self.width * (self.size - len(self.values)))
        literals = "".join(f'    "{literal_text(data[k:k + LINE_BYTES])}"\n' for k in range(0, len(data), LINE_BYTES))
        note = f"/* {len(self.values)} x {self.ctype} as {self.width}-byte little-endian values */\n"
        return f"{note}{QUIET}{declare} unsigned char {self.name}[{len(data) + 1}] =\n{literals};\n{LOUD}"

    def base(self, scope: str = "") -> str:
        """A pointer to the first element (bytes: to the first byte)."""
        return scope + self.name

    def cursor_type(self) -> str:
        return f"const {self.ctype}" if not self.blob else "const unsigned char"

    def cursor(self, variable: str, scope: str = "") -> str:
        """`const T *variable = first element`."""
        return f"{self.cursor_type()} *{variable} = {self.base(scope)}"

    def read(self, pointer: str, offset, scope: str = "") -> str:
        """Element `offset` (an int or a C expression) after `pointer` (a cursor or the base)."""
        if not self.blob:
            return f"{pointer}[{offset}]"
        if isinstance(offset, int):
            where = pointer if offset == 0 else f"{pointer} + {offset * self.width}"
        else:
            where = f"{pointer} + {self.width} * ({offset})" if self.width > 1 else f"{pointer} + ({offset})"
        return f"{scope}{self.loader}{self.kind}({where})"

    def at(self, index, scope: str = "") -> str:
        """Element `index` of the array."""
        if not self.blob:
            return f"{scope}{self.name}[{index}]"
        return self.read(self.base(scope), index, scope)

    def advance(self, count):
        """`count` elements as a cursor's step (an int, or a C expression's text)."""
        if self.width == 1:
            return count
        return count * self.width if isinstance(count, int) else f"{self.width} * {count}"


class Tables:
    """The tables of one generated file: `make` creates each; `loaders` the decisions of the loader functions the
    byte tables read through (C: static inline functions named NAME_load_KIND_; C++: inline functions of
    namespace detail), which shared/c_blob.jinja writes."""

    def __init__(self, language: str, prefix: str, scalar: str = "double"):
        self.language, self.prefix = language, prefix
        self.loader = f"{prefix}_load_" if language == "c" else "load_"
        # how code outside the tables' namespace (C++'s step_batch) names them and their loaders
        self.scope = "" if language == "c" else "detail::"
        # the coefficients' type: C's scalar; C++ tables hold doubles whatever the Scalar (converted per term)
        self.table_scalar = scalar if language == "c" else "double"
        self.made: List[Table] = []

    def name(self, key: str) -> str:
        """The array `key` (to_raw_factors) as the target names it: NAME_to_raw_factors_, kToRawFactors."""
        if self.language == "c":
            return f"{self.prefix}_{key}_"
        return "k" + "".join(part.capitalize() for part in key.split("_"))

    def column_type(self, ctype: str, packed: bool) -> str:
        return f"std::{ctype}" if packed and self.language == "cpp" else ctype

    def make(self, name: str, ctype: str, size, values: Sequence[str]) -> Table:
        table = Table(name, ctype, size, values, self.loader)
        self.made.append(table)
        return table

    def kinds(self) -> List[str]:
        return [kind for kind in KINDS if any(t.kind == kind for t in self.made)]

    def loaders(self) -> Optional[dict]:
        """The decisions of the loader functions the byte tables need (None without any), which the macro
        `loaders` of shared/c_blob.jinja writes out: `cpp`, `std` (the prefix of memcpy and the exact-width
        types), `little_endian` (the macro that says the host is little-endian, #undef'd after them), and per
        kind of table, in KINDS order, `functions`: `name`, `width` (bytes), `value_type` (what it returns),
        `floating` (a double or float, whose bits are copied into it), `bits_type` (the unsigned type the
        bytes are assembled in by shifts) and `copy_type` (the type one memcpy from the bytes fills on a
        little-endian host; None for single bytes, read as they are)."""
        kinds = self.kinds()
        if not kinds:
            return None
        cpp = self.language == "cpp"
        std = "std::" if cpp else ""
        functions = []
        for kind in kinds:
            width, c_type, cpp_type = KINDS[kind]
            value_type = cpp_type if cpp else c_type
            floating = kind in ("f64", "f32")
            bits_type = (f"{std}uint64_t" if kind == "f64" else f"{std}uint32_t") if floating else (
                f"{std}uint_least32_t" if kind == "u32" else "unsigned")
            copy_type = {"f64": value_type, "f32": value_type, "u16": f"{std}uint16_t", "u32": f"{std}uint32_t"}.get(kind)
            functions.append({"name": f"{self.loader}{kind}", "width": width, "value_type": value_type,
                              "floating": floating, "bits_type": bits_type, "copy_type": copy_type})
        return {"cpp": cpp, "std": std, "little_endian": self.little_endian_macro(), "functions": functions}

    def loaders_text(self) -> str:
        """The loader functions as the C and C++ templates write them ("" without any), for C text written
        outside a template (bench/bench_gcc.py --blob-sweep)."""
        from ..render import builtin_template_dir, environment

        data = self.loaders()
        if data is None:
            return ""
        template = environment((str(builtin_template_dir()),)).from_string(
            '{% import "shared/c_blob.jinja" as blob %}{{ blob.loaders(data) }}')
        return template.render(data=data)

    def little_endian_macro(self) -> str:
        return f"{self.prefix.upper()}_LITTLE_ENDIAN_" if self.language == "c" else f"{self.prefix.upper()}_TREERINGC_LITTLE_ENDIAN_"

