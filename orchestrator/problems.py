"""Problems found in a scenario, and where in which file they are.

A scenario is loaded and validated before anything runs, and every problem is
reported at once (docs/architecture.md, principle 6: every failure names where it
happened). tomllib gives no line numbers, so :class:`SourceIndex` finds them by
scanning the TOML text: the line where a key, a table header or a connection
string appears. That is good enough to point an editor at the right place.
"""
from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Literal, Sequence

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Problem:
    """One finding: ``str(problem)`` renders ``file:line: key: message (hint: ...)``."""

    severity: Severity
    message: str
    file: str | None = None
    line: int | None = None
    key: str | None = None
    hint: str | None = None

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file + (f":{self.line}" if self.line else "") + ": "
        elif self.line:
            where = f"line {self.line}: "
        key = f"{self.key}: " if self.key else ""
        prefix = "warning: " if self.severity == "warning" else ""
        hint = f" (hint: {self.hint})" if self.hint else ""
        return f"{where}{prefix}{key}{self.message}{hint}"


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``.problems`` lists every error and warning."""

    def __init__(self, problems: Sequence[Problem]):
        self.problems: list[Problem] = list(problems)
        errors = [p for p in self.problems if p.severity == "error"]
        shown = errors or self.problems
        text = "\n".join(str(p) for p in shown)
        super().__init__(f"{len(errors)} error(s) in scenario:\n{text}")

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]


@dataclass(frozen=True)
class Location:
    """Where a piece of a scenario came from: a file (or builtin name) and a line."""

    file: str | None
    line: int | None = None


class Collector:
    """Problems found so far, each with its location: a loader reports every
    problem it finds and raises one :class:`ScenarioError` at the end."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def add(self, severity: Severity, message: str, loc: Location | None, key: str | None,
            hint: str | None = None) -> None:
        self.problems.append(Problem(severity, message, loc.file if loc else None,
                                     loc.line if loc else None, key, hint))

    def error(self, message: str, loc: Location | None, key: str | None, hint: str | None = None) -> None:
        self.add("error", message, loc, key, hint)

    def warning(self, message: str, loc: Location | None, key: str | None, hint: str | None = None) -> None:
        self.add("warning", message, loc, key, hint)

    @property
    def has_errors(self) -> bool:
        return any(p.severity == "error" for p in self.problems)


def display_path(path: "Path | str") -> str:
    """A path as shown in problems: relative to the working directory when inside it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(path)


def nearest(name: str, candidates: Iterable[str]) -> str | None:
    """The closest candidate to ``name`` by difflib's ratio, or None."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.5)
    return matches[0] if matches else None


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    best = nearest(name, candidates)
    return f"did you mean {best!r}?" if best else None


def sort_problems(problems: Iterable[Problem]) -> list[Problem]:
    """Errors and warnings in file, line order (stable for equal positions)."""
    return sorted(problems, key=lambda p: (p.file or "", p.line or 0))


# --------------------------------------------------------------------------- #
# Line numbers in TOML text                                                     #
# --------------------------------------------------------------------------- #

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*((?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'))*)\s*=")
_PART = re.compile(r"[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'")


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"|\'[^\']*\'')


def _bracket_depth(line: str) -> int:
    """Open [ and { minus closed ones, outside strings and comments: > 0 means
    a value (array, inline table) continues on the next line."""
    code = _STRING.sub('""', line).split("#", 1)[0]
    return code.count("[") + code.count("{") - code.count("]") - code.count("}")


def _split_key(text: str) -> tuple[str, ...]:
    return tuple(p.strip("\"'") for p in _PART.findall(text))


def _in_arrays(parts: tuple[str, ...], counters: dict[tuple, int]) -> tuple:
    """A header's key path with the element index of each array of tables it is
    inside: ``[for.instances.D]`` after the second ``[[for]]`` is
    ``("for", 1, "instances", "D")``, as TOML reads it (the array's last element)."""
    path: tuple = ()
    for n, part in enumerate(parts):
        path += (part,)
        if n < len(parts) - 1 and path in counters:
            path += (counters[path] - 1,)
    return path


class SourceIndex:
    """Map key paths of one TOML document to the line where they are written.

    Handles ``[table]`` and ``[[array]]`` headers (an array-of-tables element is
    addressed by its index, e.g. ``("connections", 2, "from")``) and dotted keys.
    A key inside an inline table is found by searching for it, then for its
    value, below the line of its nearest indexed parent.
    """

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self._paths: dict[tuple, int] = {}
        self._ends: dict[tuple, int] = {}
        counters: dict[tuple, int] = {}
        current: tuple = ()
        in_multiline: str | None = None
        depth = 0                      # inside a multi-line array value
        for number, raw in enumerate(self.lines, start=1):
            line = raw
            if in_multiline:
                if in_multiline in line:
                    in_multiline = None
                continue
            if depth > 0:
                depth = max(0, depth + _bracket_depth(line))
                continue
            header = _HEADER.match(line)
            if header and not _KEY.match(line):
                parts = _in_arrays(_split_key(header.group(2)), counters)
                if header.group(1) == "[[":
                    index = counters.get(parts, 0)
                    counters[parts] = index + 1
                    current = parts + (index,)
                    self._paths.setdefault(parts, number)
                else:
                    current = parts
                self._paths.setdefault(current, number)
                continue
            key = _KEY.match(line)
            if key:
                path = current + _split_key(key.group(1))
                self._paths.setdefault(path, number)
                rest = line[key.end():]
                for quote in ('"""', "'''"):
                    if rest.count(quote) == 1:
                        in_multiline = quote
                if not in_multiline:
                    depth = max(0, _bracket_depth(rest))

    def has(self, path: Sequence[str | int]) -> bool:
        """Whether ``path`` is written as a header or a key of its own."""
        return tuple(path) in self._paths

    def line_of(self, path: Sequence[str | int], needle: str | None = None) -> int | None:
        """Line of ``path``; if it is not written as such (inline tables,
        arrays), the line below its nearest known parent where the last key or
        ``needle`` (e.g. a connection string) appears, else the parent's line."""
        path = tuple(path)
        if path in self._paths and needle is None:
            return self._paths[path]
        for cut in range(len(path), -1, -1):
            parent = path[:cut]
            if parent in self._paths or cut == 0:
                start = self._paths.get(parent, 1)
                break
        if cut == len(path) and needle is None:
            return start
        words: list[str] = []
        if needle:
            words.append(needle)
        if cut < len(path) and isinstance(path[-1], str):
            words.append(path[-1])
        end = self._section_end(start)
        for word in words:
            found = self._search(word, start, end)
            if found:
                return found
        return start if cut > 0 else None

    def element_line(self, array: Sequence[str], index: int, first_key: str) -> int | None:
        """Line of element ``index`` of an array of tables: its ``[[array]]``
        header, or, for an inline array ``array = [ {...}, ... ]``, the line of
        the index-th ``first_key =`` after it."""
        array = tuple(array)
        if (*array, index) in self._paths:
            return self._paths[(*array, index)]
        start = self._paths.get(array)
        if start is None:
            return None
        pattern = re.compile(r"(?<![A-Za-z0-9_\"'])" + re.escape(first_key) + r"\s*=")
        seen = 0
        for number in range(start, self._section_end(start) + 1):
            for _ in pattern.finditer(self.lines[number - 1]):
                if seen == index:
                    return number
                seen += 1
        return start

    def search_from(self, start: int | None, needle: str) -> int | None:
        """First line at or after ``start`` (within its table) where ``needle`` appears."""
        if start is None:
            return None
        return self._search(needle, start, self._section_end(start))

    def _section_end(self, start: int) -> int:
        """Last line before the next table header after ``start``."""
        for number in range(start + 1, len(self.lines) + 1):
            line = self.lines[number - 1]
            if _HEADER.match(line) and not _KEY.match(line):
                return number - 1
        return len(self.lines)

    def _search(self, word: str, start: int, end: int) -> int | None:
        pattern = re.compile(r"(?<![A-Za-z0-9_.])[\"']?" + re.escape(word) + r"[\"']?(?![A-Za-z0-9_])")
        for number in range(start, end + 1):
            text = self.lines[number - 1].split("#", 1)[0] if "#" in self.lines[number - 1] else self.lines[number - 1]
            if pattern.search(text):
                return number
        return None
