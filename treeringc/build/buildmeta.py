"""Build-tool integration: Make depfiles, the list of outputs a compile would write, and the report that
decides what `--check` / `--diff` print and which exit code they return (one mode, as in black)."""
from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

from ..errors import EXIT_OK, EXIT_OUT_OF_DATE, OutputError
from .writer import PlannedFile


# --- depfiles -----------------------------------------------------------------------------------------
# What Make cannot be told to take literally, and why: refused with a reason rather than written wrong.
_MAKE_REFUSED = {
    ";": "';' would start a recipe that Make runs",
    "=": "'=' would make the line a variable assignment",
    "%": "'%' would make the rule a pattern rule",
    "|": "'|' starts the order-only prerequisites",
    "(": "'(' is Make's archive-member syntax, lib(member)",
    ")": "')' is Make's archive-member syntax, lib(member)",
    "*": "'*' is a Make wildcard (Ninja reads no escape for it)",
    "?": "'?' is a Make wildcard (Ninja reads no escape for it)",
    "[": "'[' is a Make wildcard (Ninja reads no escape for it)",
    "]": "']' is a Make wildcard (Ninja reads no escape for it)",
    "$": "'$' would be expanded again by a Makefile that uses .SECONDEXPANSION",
    "`": "'`' is command substitution in the shell Make hands recipes to",
}


def make_escape(path: str) -> str:
    """`path` as one word of a Make rule that GNU Make and Ninja read as exactly `path`, or an OutputError.

    Space and `#` get a backslash (and the backslashes before them double), `:` gets a backslash, a leading
    `~` (tilde expansion) gets `./`. Characters that no escape makes literal
    in both tools (`_MAKE_REFUSED`: `;` would even smuggle in a recipe), control characters, a trailing backslash or space and special
    target names (`.PHONY`, `.SECONDEXPANSION`, ...) are refused."""
    for ch in path:
        if ch in _MAKE_REFUSED:
            raise OutputError(path, f"a depfile cannot name this path: {_MAKE_REFUSED[ch]}", "rename the file")
        if ord(ch) < 0x20 or ord(ch) == 0x7F:
            raise OutputError(path, f"a depfile cannot name a path containing the control character "
                              f"U+{ord(ch):04X}", "rename the file")
    if path.startswith(".") and path[1:] and all(c.isupper() or c == "_" for c in path[1:]):
        raise OutputError(path, "a depfile cannot name this path: Make reads it as a special target",
                          "rename the file")
    if path.endswith(("\\", " ")):
        raise OutputError(path, "a depfile cannot name this path: Make reads no trailing backslash or space "
                          "literally (a backslash would continue the line)", "rename the file")
    if path.endswith("&"):
        raise OutputError(path, "a depfile cannot name this path: a trailing '&' before ':' makes grouped targets",
                          "rename the file")
    if path.startswith("~"):
        path = "./" + path
    out: List[str] = []
    backslashes = 0
    for ch in path:
        if ch == "\\":
            backslashes += 1
            out.append(ch)
            continue
        if ch in " #":
            out.append("\\" * backslashes + "\\" + ch)
        elif ch == ":":
            out.append("\\:")
        else:
            out.append(ch)
        backslashes = 0
    return "".join(out)


def template_inputs(templates: Optional[Path]) -> Tuple[str, ...]:
    """The template directory and every file below it (hidden files skipped), in a fixed order."""
    if templates is None:
        return ()
    found = [str(templates)]
    for directory, subdirectories, files in os.walk(templates):
        subdirectories[:] = sorted(d for d in subdirectories if not d.startswith("."))
        found += [os.path.join(directory, f) for f in sorted(files) if not f.startswith(".")]
    return tuple(found)


@dataclass(frozen=True)
class Rule:
    targets: Tuple[str, ...]
    prerequisites: Tuple[str, ...]


def depfile_text(rules: Sequence[Rule], phony: Sequence[str] = ()) -> str:
    """One Make rule per spec, plus an empty rule for each name in `phony` (like GCC's -MP) so that deleting
    a template file makes Make rerun treeringc instead of stopping with 'No rule to make target'."""
    lines = []
    for rule in rules:
        words = [make_escape(t) for t in rule.targets]
        lines.append(" ".join(words) + ":" + "".join(f" \\\n  {make_escape(p)}" for p in rule.prerequisites))
    for name in phony:
        lines.append(f"\n{make_escape(name)}:")
    return "\n".join(lines) + "\n"


# --- one run over several specs ------------------------------------------------------------------------
@dataclass(frozen=True)
class Batch:
    planned: Tuple[PlannedFile, ...]       # every output of every spec, in command-line order
    rules: Tuple[Rule, ...]                # one depfile rule per spec
    template_files: Tuple[str, ...]        # --templates and the files below it (inputs of every rule)
    notes: Tuple[str, ...] = ()            # said after a successful run (spec.notes)
    summaries: Tuple[str, ...] = ()        # per compiled spec: "name: N moments, coordinates, form"

    def summary_line(self, written: Sequence[Path], seconds: float) -> str:
        """The one line a successful compile prints: what was written (or that all was current), the
        basis of each spec compiled, and the time taken."""
        outputs = [str(item.path) for item in self.planned]
        if not self.summaries:
            return f"treeringc: up to date: {', '.join(outputs)}"
        changed = {str(path) for path in written}
        unchanged = len(outputs) - len(changed)
        what = f"wrote {', '.join(o for o in outputs if o in changed)}" if changed else "nothing to write"
        if changed and unchanged:
            what += f" ({unchanged} unchanged)"
        return f"treeringc: {what} ({'; '.join(self.summaries)}) in {seconds:.2f} s"

    def depfile(self, path: str, targets: Sequence[str] = ()) -> PlannedFile:
        """The Make rules of this run; `targets` (like `cc -MT`) replaces the outputs as the targets."""
        rules = self.rules
        if targets:
            prerequisites = tuple(dict.fromkeys(p for rule in self.rules for p in rule.prerequisites))
            rules = (Rule(tuple(targets), prerequisites),)
        return PlannedFile(Path(path), depfile_text(rules, self.template_files[1:]))

    def protected(self) -> Tuple[Path, ...]:
        """Inputs that no output may overwrite."""
        specs = [p for rule in self.rules for p in rule.prerequisites]
        return tuple(Path(p) for p in specs) + tuple(Path(p) for p in self.template_files)


# --- check / diff report --------------------------------------------------------------------------------
@dataclass(frozen=True)
class OutputStatus:
    path: Path
    old: Optional[bytes]    # None: the file does not exist yet
    new: bytes

    @property
    def up_to_date(self) -> bool:
        return self.old == self.new

    def diff(self) -> str:
        """A unified diff from the file on disk to the file treeringc would write."""
        name = str(self.path)
        if b"\0" in self.new or (self.old is not None and b"\0" in self.old):   # a tables file: as git says it
            return f"Binary files {'/dev/null' if self.old is None else f'a/{name}'} and b/{name} differ\n"
        old_lines = [] if self.old is None else self.old.decode("utf-8", "replace").splitlines(keepends=True)
        new_lines = self.new.decode("utf-8", "replace").splitlines(keepends=True)
        return "".join(_terminated(difflib.unified_diff(
            old_lines, new_lines, "/dev/null" if self.old is None else f"a/{name}", f"b/{name}")))


def _terminated(lines):
    for line in lines:
        yield line if line.endswith("\n") else line + "\n\\ No newline at end of file\n"


@dataclass(frozen=True)
class Report:
    """What a run found for each output. `--check` and `--diff` are one mode: nothing is written and the
    exit code says whether anything would change; `--diff` also prints what."""

    statuses: Tuple[OutputStatus, ...]

    @classmethod
    def of(cls, planned: Sequence[PlannedFile]) -> "Report":
        return cls(tuple(OutputStatus(p.path, p.existing(), p.data) for p in planned))

    @property
    def stale(self) -> Tuple[OutputStatus, ...]:
        return tuple(s for s in self.statuses if not s.up_to_date)

    @property
    def exit_code(self) -> int:
        return EXIT_OUT_OF_DATE if self.stale else EXIT_OK

    def summary(self) -> List[str]:
        """One line per stale output and a closing count, for standard error."""
        lines = [f"treeringc: {'missing' if s.old is None else 'out of date'}: {s.path}" for s in self.stale]
        n, total = len(self.stale), len(self.statuses)
        if n:
            lines.append(f"treeringc: {n} of {total} output{'s' if total != 1 else ''} would change")
        else:
            lines.append(f"treeringc: {total} output{'s' if total != 1 else ''} up to date")
        return lines

    def diff(self) -> str:
        return "".join(s.diff() for s in self.stale)
