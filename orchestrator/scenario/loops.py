"""``[[for]]`` blocks: instances and connections generated from an index range
(docs/scenario-format.md, "Generated instances: [[for]]").

A block names an index (default ``j``), its ``first`` (default 1) and ``last``
values (integers or expressions, both included) and a body of ``instances`` and
``connections`` written once. For each index value the body is copied with

* every string (instance names, ``fmu``, ``from``/``to``, ``vars``/``map``/
  ``pairs`` names, parameter names and string values) read as a template:
  ``{expr}`` is replaced by the expression's value (``"D{j + 1}"`` -> ``"D3"``),
  ``{{`` and ``}}`` are literal braces;
* every ``{ expr = "..." }`` value given the index (``j`` is a name in it),
  evaluated later with the other values of its instance;

and merged like a layer of its file: the same depth (so that a more derived
file or ``--set`` still wins), the same file:line (the template's). The blocks
are expanded after the whole chain and ``--set`` are merged, so ``--set
axles=4`` re-generates everything that depends on ``axles``. Generated
instances take the place of their block in the file order.
"""
from __future__ import annotations

from typing import Any, Sequence

from ..problems import Collector, Location, SourceIndex, did_you_mean
from .chain import Layer
from .expr import FUNCTIONS, CONSTANTS, Evaluator, ExpressionError, UpstreamError, bind, is_expr
from .merge import NAME, TOP_SYMBOLS, Merged, keypath, merge_layer

LOOP_KEYS = ("index", "first", "last", "instances", "connections", "description")
#: index values one block may generate: a typo such as last = 10 ** 9 is refused, not run
MAX_ITERATIONS = 1000


class TemplateIndex:
    """The line index of a generated body: a concrete key path (``instances.D3``)
    is looked up as the template's (``for[i].instances."D{j}"``)."""

    def __init__(self, base: SourceIndex, prefix: tuple, strings: dict[str, str]):
        self.base, self.prefix, self.strings = base, prefix, strings

    def _path(self, path: Sequence[str | int]) -> tuple:
        return (*self.prefix, *(self.strings.get(p, p) if isinstance(p, str) else p for p in path))

    def _needle(self, needle: str | None) -> str | None:
        return self.strings.get(needle, needle) if needle is not None else None

    def has(self, path: Sequence[str | int]) -> bool:
        return self.base.has(self._path(path))

    def line_of(self, path: Sequence[str | int], needle: str | None = None) -> int | None:
        return self.base.line_of(self._path(path), self._needle(needle))

    def element_line(self, array: Sequence[str], index: int, first_key: str) -> int | None:
        return self.base.element_line(self._path(array), index, first_key)

    def search_from(self, start: int | None, needle: str) -> int | None:
        return self.base.search_from(start, self._needle(needle) or needle)


def fill(template: str, index: str, value: int, ev: Evaluator) -> str:
    """``template`` with each ``{expr}`` replaced by its value at ``index = value``."""
    out, i, n = [], 0, len(template)
    while i < n:
        c = template[i]
        if c in "{}" and template[i:i + 2] in ("{{", "}}"):
            out.append(c)
            i += 2
        elif c == "{":
            end = template.find("}", i)
            if end < 0:
                raise ExpressionError(f"unclosed {{ in {template!r}", "write {{ for a literal brace")
            text = template[i + 1:end].strip()
            if not text:
                raise ExpressionError(f"empty {{}} in {template!r}", "e.g. \"D{j}\" or \"S{j + 1}\"")
            got = ev.value({"expr": bind(text, {index: value})})
            if isinstance(got, float) and got.is_integer():
                got = int(got)           # "axle{j / 1}" is axle2, not axle2.0
            out.append(str(got))
            i = end + 1
        elif c == "}":
            raise ExpressionError(f"unmatched }} in {template!r}", "write }} for a literal brace")
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _instantiate(body: Any, index: str, value: int, ev: Evaluator, strings: dict[str, str]) -> Any:
    """A copy of ``body`` at one index value (templates filled, expressions bound)."""
    if is_expr(body):
        text = body["expr"]
        return {"expr": bind(text, {index: value})} if isinstance(text, str) else body
    if isinstance(body, dict):
        return {_string(k, index, value, ev, strings): _instantiate(v, index, value, ev, strings)
                for k, v in body.items()}
    if isinstance(body, list):
        return [_instantiate(v, index, value, ev, strings) for v in body]
    if isinstance(body, str):
        return _string(body, index, value, ev, strings)
    return body


def _string(text: str, index: str, value: int, ev: Evaluator, strings: dict[str, str]) -> str:
    if "{" not in text and "}" not in text:
        return text
    try:
        filled = fill(text, index, value, ev)
    except ExpressionError as exc:
        exc.template = text              # type: ignore[attr-defined]  # located by its text
        raise
    strings.setdefault(filled, text)
    return filled


def _line_of_text(layer: Layer, start: int | None, text: str | None) -> int | None:
    """The first line at or below ``start`` where ``text`` (a template) is written."""
    lines = getattr(layer.index, "lines", [])
    for number in range(start or 1, len(lines) + 1):
        if text and text in lines[number - 1]:
            return number
    return start


def _bound(block: dict, key: str, default: int | None, loc: Location, what: str, ev: Evaluator,
           out: Collector) -> int | None:
    if key not in block:
        if default is None:
            out.error(f"{what} has no {key!r}", loc, what, f"add {key} = ... (an integer or an expression, "
                      "e.g. last = { expr = \"axles\" })")
        return default
    try:
        value = ev.value(block[key])
    except UpstreamError:
        return None
    except ExpressionError as exc:
        out.error(str(exc), loc, f"{what}.{key}", exc.hint)
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        out.error(f"{key} of a [[for]] block must be an integer, got {value!r}", loc, f"{what}.{key}",
                  "e.g. first = 1, last = { expr = \"axles - 1\" }")
        return None
    return value


def expand_loops(merged: Merged, ev: Evaluator, out: Collector) -> None:
    """Merge every ``[[for]]`` block's generated instances and connections into
    ``merged`` (each at its own file's depth and lines), then put the instances in
    file order. ``ev`` evaluates the ranges and templates."""
    if not merged.loops:
        return
    for layer, blocks in merged.loops:
        if isinstance(blocks, dict):
            blocks = [blocks]
        if not isinstance(blocks, list):
            out.error("for must be an array of tables", layer.loc(("for",)), "for",
                      "write each block as [[for]] with index, first, last and its instances and connections")
            continue
        for i, block in enumerate(blocks):
            _expand_block(layer, i, block, merged, ev, out)
    order = sorted(merged.instances, key=lambda name: merged.instance_rank.get(name, (1 << 30, 0, 0)))
    merged.instances = {name: merged.instances[name] for name in order}


def _expand_block(layer: Layer, i: int, block: Any, merged: Merged, ev: Evaluator, out: Collector) -> None:
    what = keypath(("for", i))
    loc = Location(layer.label, layer.index.element_line(("for",), i, "index") or layer.index.line_of(("for",)))
    if not isinstance(block, dict):
        out.error("a [[for]] block must be a table", loc, what, "[[for]] then index = \"j\", first = 1, last = ...")
        return
    for key in block:
        if key not in LOOP_KEYS:
            out.error(f"unknown key {key!r} in a [[for]] block", layer.loc(("for", i, key)), f"{what}.{key}",
                      did_you_mean(key, LOOP_KEYS) or f"valid keys: {', '.join(LOOP_KEYS)}")
    index = block.get("index", "j")
    taken = set(merged.let) | set(TOP_SYMBOLS) | set(FUNCTIONS) | set(CONSTANTS) | {"params"}
    if not isinstance(index, str) or not NAME.match(index) or index in taken:
        out.error(f"invalid index name {index!r}", layer.loc(("for", i, "index")), f"{what}.index",
                  "an index is an identifier that is not a let name, a top-level key, params, pi or a function")
        return
    first = _bound(block, "first", 1, layer.loc(("for", i, "first")), what, ev, out)
    last = _bound(block, "last", None, layer.loc(("for", i, "last")) if "last" in block else loc, what, ev, out)
    if first is None or last is None:
        return
    if last - first + 1 > MAX_ITERATIONS:
        out.error(f"[[for]] from {first} to {last} would generate {last - first + 1} copies; "
                  f"at most {MAX_ITERATIONS}", layer.loc(("for", i, "last")), f"{what}.last")
        return
    body = {k: block[k] for k in ("instances", "connections") if k in block}
    seen: set[tuple] = set()     # a template's problem is reported once, at its first index value
    for value in range(first, last + 1):
        strings: dict[str, str] = {}
        got = Collector()
        try:
            data = _instantiate(body, index, value, ev, strings)
        except UpstreamError:
            return
        except ExpressionError as exc:
            line = _line_of_text(layer, loc.line, getattr(exc, "template", None))
            out.error(f"{exc} (at {index} = {value})", Location(layer.label, line), what, exc.hint)
            return
        generated = Layer(layer.label, layer.base_dir, data, TemplateIndex(layer.index, ("for", i), strings),
                          layer.depth)                                     # type: ignore[arg-type]
        merge_layer(generated, merged, got)
        for p in got.problems:
            if (p.file, p.line, p.severity) not in seen:
                seen.add((p.file, p.line, p.severity))
                out.add(p.severity, f"{p.message} (at {index} = {value})", Location(p.file, p.line), p.key, p.hint)
