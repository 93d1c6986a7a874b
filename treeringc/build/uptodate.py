"""Up-to-date outputs without compiling: the stamp every generated file carries, and the check that a
compile would change nothing.

The stamp names the treeringc version, the spec's content digest and, when any option differs from its
default, a key of the options ("options 1f2e..."), so a generated file says exactly what produced it. A
compile whose outputs all carry the stamp it would write is a no-op: `treeringc compile` checks that first
and then returns without importing SymPy, numpy or Jinja (bench/bench_startup.py measures it). The check is
conservative: any doubt (a stamp wrapped or escaped in its comment, standard input, a missing file) means
compiling as usual, which decides.

This module imports only the standard library, PyYAML (via yamltree) and treeringc.options.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

from .._version import __version__
from .buildmeta import Batch, Rule, template_inputs
from ..errors import TreeringcError
from ..backends import tables_file
from ..backends.stamps import body_digest, options_key, stamp_text
from ..options import STAMP_TAGS, TARGETS, Options, for_target
from .writer import PlannedFile, check_plan, target_paths

STAMP_BYTES = 4096   # the stamp sits in a file's first lines; no need to read a large file whole


def output_names(spec_name: str, language: str) -> Tuple[str, ...]:
    """The file names `render` gives the outputs of a spec called `spec_name`."""
    return tuple(pattern.format(name=spec_name) for _, pattern in TARGETS[language])


def _spec_identity(path: str):
    """(name, content digest) of the spec at `path`, or None when it cannot be read as a spec mapping with
    a string `name` (compiling then reports why)."""
    from ..frontend.yamltree import MAX_SPEC_BYTES, Mapping, Scalar, content_digest, parse_yaml

    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_SPEC_BYTES + 1)
        root = parse_yaml(data, path)
    except (OSError, TreeringcError):
        return None
    if not isinstance(root, Mapping):
        return None
    names = [value for key, value in root.items if key.value == "name"]
    if len(names) != 1 or not isinstance(names[0], Scalar):
        return None
    return names[0].value, content_digest(root)


def _carrying(path: Path, sealed_stamp: str) -> Optional[bytes]:
    """The bytes of the file at `path` if it carries `sealed_stamp` (a stamp with its body placeholder) in
    its first lines, sealed with the digest of the file as it is, else None."""
    placeholder = sealed_stamp.encode("utf-8")
    before, _, after = placeholder.partition(b", body ")
    after = after[16:]
    try:
        with open(path, "rb") as handle:
            head = handle.read(STAMP_BYTES)
            start = head.find(before + b", body ")
            if start < 0:
                return None
            digest_at = start + len(before) + len(b", body ")
            digest = head[digest_at:digest_at + 16]
            if head[digest_at + 16:digest_at + 16 + len(after)] != after:
                return None
            data = head + handle.read()
    except OSError:
        return None
    unsealed = data[:start] + placeholder + data[digest_at + 16 + len(after):]
    return data if body_digest(unsealed).encode("ascii") == digest else None


def _current_tables(path: Path, digest: str, size: int) -> Optional[PlannedFile]:
    """The tables file at `path` if it holds the payload of sha256 `digest` in `size` bytes, else None."""
    try:
        if path.stat().st_size != size:
            return None
        data = path.read_bytes()
    except OSError:
        return None
    return PlannedFile(path, data) if tables_file.matches(data, digest, size) else None


def current_batch(spec_paths: Sequence[str], language: str, output: str, options: Options) -> Optional[Batch]:
    """The run `compile_batch` would plan, if every output of every spec already carries the stamp that run
    would write (the planned contents are then the files as they are on disk, so nothing changes); None
    when anything needs compiling."""
    if language not in TARGETS or any(path == "-" for path in spec_paths):
        return None
    try:
        key = options_key(for_target(options, language))
        templates = template_inputs(options.templates)
    except OSError:
        return None
    planned: List[PlannedFile] = []
    rules: List[Rule] = []
    for spec_path in spec_paths:
        identity = _spec_identity(spec_path)
        if identity is None:
            return None
        name, digest = identity
        stamp = stamp_text(__version__, os.path.basename(spec_path), digest, key,   # with the placeholder
                           tag=STAMP_TAGS.get(language))
        outputs = []
        for path in target_paths(output_names(name, language), output):
            data = _carrying(path, stamp)
            if data is None:
                return None
            outputs.append(PlannedFile(path, data))
            reference = tables_file.referenced(data)
            if reference is not None:   # the module's tables file, current when its payload is the named one
                tables = _current_tables(path.parent / reference[0], *reference[1:])
                if tables is None:
                    return None
                outputs.append(tables)
        planned += outputs
        rules.append(Rule(tuple(str(p.path) for p in outputs), (spec_path,) + templates))
    batch = Batch(tuple(planned), tuple(rules), templates)
    try:
        check_plan(batch.planned, batch.protected())
    except TreeringcError:
        return None   # compiling reports it
    return batch
