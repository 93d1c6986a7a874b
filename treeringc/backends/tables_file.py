"""The tables file of a large Python-family module (issue 29): the bytes of its tables (shared/python_table.py,
shared/python_program.py) in one file beside the module, `<module>_tables.bin`, which the module maps with
np.memmap at import instead of compiling megabytes of base64 string literals (CPython compiles those at
~20 ms per MB; the central order-8 car's 60 MB module took 1.7 s and 275 MB to import).

The format, little-endian throughout:
- bytes 0..15: MAGIC;
- bytes 16..47: the sha256 of the payload (every byte from HEADER_BYTES on);
- bytes 48..55: the file's size in bytes (unsigned 64-bit);
- bytes 56..63: zero;
- from HEADER_BYTES: the arrays, each starting at a multiple of ALIGN (zero bytes between), in the order the
  module lists them; the module prints each array's dtype, offset and length.
The module checks the magic, size and digest in the header at import (not the payload's own digest: that
would cost a read of the whole file); the up-to-date check (build/uptodate.py) hashes the payload.

Standard library only, like stamps.py: the up-to-date check reads the reference without SymPy or numpy.
"""
from __future__ import annotations

import hashlib
import re
import struct
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

MAGIC = b"treeringc tables"
HEADER_BYTES = 64
ALIGN = 64   # a cache line: every array starts aligned for any dtype
SUFFIX = "_tables.bin"
# how the module names its tables file, its payload digest and its size (python_table.jinja prints it)
REFERENCE = re.compile(rb"^_TABLES_FILE = _tables_file\('([^'\\/]+)', '([0-9a-f]{64})', ([0-9]+)\)$", re.M)


@dataclass(frozen=True)
class TablesFile:
    """A packed tables file: its `name` (beside the module), its bytes, and the payload's sha256."""

    name: str
    data: bytes
    digest: str

    @property
    def size(self) -> int:
        return len(self.data)


def file_name(module_file: str) -> str:
    """The tables file of the module file `module_file` (car8.py -> car8_tables.bin)."""
    return module_file.rsplit(".", 1)[0] + SUFFIX


def _padded(offset: int) -> int:
    return -offset % ALIGN


def pack(name: str, chunks: Sequence[bytes]) -> Tuple[TablesFile, Tuple[int, ...]]:
    """The tables file holding `chunks` in order, and the offset of each in it."""
    offsets, position = [], HEADER_BYTES
    parts = []
    for chunk in chunks:
        offsets.append(position)
        parts.append(chunk + b"\0" * _padded(len(chunk)))
        position += len(parts[-1])
    payload = b"".join(parts)
    digest = hashlib.sha256(payload).digest()
    header = MAGIC + digest + struct.pack("<Q", HEADER_BYTES + len(payload)) + b"\0" * 8
    return TablesFile(name, header + payload, digest.hex()), tuple(offsets)


def referenced(module: bytes) -> Optional[Tuple[str, str, int]]:
    """(name, payload digest, size) of the tables file the module text `module` reads, or None."""
    found = REFERENCE.search(module)
    if found is None:
        return None
    return found.group(1).decode("utf-8"), found.group(2).decode("ascii"), int(found.group(3))


def matches(data: bytes, digest: str, size: int) -> bool:
    """Whether `data` is a whole tables file of this payload digest and size (the payload hashed)."""
    return (len(data) == size and data[:len(MAGIC)] == MAGIC and data[16:48].hex() == digest
            and hashlib.sha256(data[HEADER_BYTES:]).hexdigest() == digest)
