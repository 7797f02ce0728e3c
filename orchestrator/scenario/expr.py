"""The expression language of scenario files: ``{ expr = "..." }``
(docs/scenario-format.md, "Expressions").

A small arithmetic over numbers, ``let`` names, the top-level values, ``pi``,
a few math functions and the read-only parameter set ``params.<group>.<field>``
(components.parameters.DEFAULT). It is evaluated by walking Python's AST; no
Python code is run. Every evaluation is bounded, so that no file can hang or
exhaust the loader (tests/orchestrator/test_config_expr.py):

* an expression is at most MAX_TEXT characters and MAX_STEPS evaluated nodes
  (``let`` names it uses included), nested at most MAX_DEPTH deep;
* integers stay within MAX_INT_BITS bits (``10 ** 10 ** 8`` is refused before
  it is computed, from the operands' sizes);
* every intermediate and final float is finite;
* strings only concatenate (``+``, or an f-string of names and numbers),
  up to MAX_TEXT characters.

Comparisons (``j == axles``, ``1 < j < axles``), ``and``/``or`` and the
conditional ``a if c else b`` choose between values, e.g. an axle's role in a
``[[for]]`` block (orchestrator/scenario/loops.py); :func:`bind` gives a loop's
index its value in an expression's text.
"""
from __future__ import annotations

import ast
import math
from typing import Any, Callable

from ..problems import Collector, Location, did_you_mean

MAX_TEXT = 10_000
MAX_STEPS = 10_000
MAX_DEPTH = 200
#: integers of up to 64 bits (a seed, a count); FMI Integers are narrower (validate checks int32)
MAX_INT_BITS = 64

FUNCTIONS: dict[str, Callable[..., Any]] = {
    name: getattr(math, name) for name in (
        "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sqrt", "hypot",
        "radians", "degrees", "exp", "log", "floor", "ceil")
}
FUNCTIONS.update(abs=abs, min=min, max=max, round=round, int=int, float=float)
CONSTANTS = {"pi": math.pi}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.FloorDiv: lambda a, b: a // b, ast.Mod: lambda a, b: a % b,
           ast.Pow: lambda a, b: a ** b}
_UNARY = {ast.USub: lambda a: -a, ast.UAdd: lambda a: +a, ast.Not: lambda a: not a}
_COMPARE = {ast.Eq: lambda a, b: a == b, ast.NotEq: lambda a, b: a != b, ast.Lt: lambda a, b: a < b,
            ast.LtE: lambda a, b: a <= b, ast.Gt: lambda a, b: a > b, ast.GtE: lambda a, b: a >= b}


class ExpressionError(ValueError):
    def __init__(self, message: str, hint: str | None = None, cycle: frozenset[str] | None = None):
        super().__init__(message)
        self.hint = hint
        self.cycle = cycle


class UpstreamError(ExpressionError):
    """An expression uses a name whose own error is already reported."""


def bind(text: str, names: dict[str, int]) -> str:
    """The expression ``text`` with each of ``names`` (a loop's index) replaced by
    its value, e.g. ``bind("j + 1", {"j": 2}) == "2 + 1"``. Text that does not parse
    is returned as is: its syntax error is reported where it is evaluated."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, RecursionError, MemoryError, ValueError):
        return text

    class _Bind(ast.NodeTransformer):
        def visit_Name(self, node: ast.Name) -> ast.AST:
            return ast.copy_location(ast.Constant(names[node.id]), node) if node.id in names else node

    return ast.unparse(_Bind().visit(tree))


def is_expr(value: Any) -> bool:
    return isinstance(value, dict) and set(value) == {"expr"}


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


class Params:
    """Read-only view of components.parameters.DEFAULT for expressions (``params.task.x0``)."""

    def __init__(self, obj: Any, path: str):
        self._obj, self.path = obj, path

    def get(self, name: str) -> Any:
        if name.startswith("_"):
            raise ExpressionError(f"{self.path}.{name} is private")
        try:
            value = getattr(self._obj, name)
        except AttributeError:
            names = [n for n in dir(self._obj) if not n.startswith("_") and not callable(getattr(self._obj, n))]
            raise ExpressionError(f"{self.path} has no {name!r}", did_you_mean(name, names)) from None
        if callable(value):
            raise ExpressionError(f"{self.path}.{name} is a method, not a value")
        if isinstance(value, (bool, int, float, str, tuple)):
            return value
        return Params(value, f"{self.path}.{name}")


def default_params() -> Params:
    from ...components.parameters import DEFAULT  # the one parameter set (preamble rule)
    return Params(DEFAULT, "params")


def _check_int(value: int, text: str) -> int:
    if value.bit_length() > MAX_INT_BITS:
        raise ExpressionError(f"integer result of {text!r} has {value.bit_length()} bits; at most {MAX_INT_BITS}",
                              "write a float (e.g. 1e30) for a large number")
    return value


def _check_result(value: Any, text: str) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return _check_int(value, text)
    if isinstance(value, float) and not math.isfinite(value):
        raise ExpressionError(f"expression {text!r} is not finite ({value})",
                              "every value of a scenario is a finite number")
    if isinstance(value, str) and len(value) > MAX_TEXT:
        raise ExpressionError(f"string result of {text!r} is longer than {MAX_TEXT} characters")
    return value


def _power(a: Any, b: Any, text: str) -> Any:
    """a ** b, refusing from the operands' sizes an integer result that could not be held."""
    if isinstance(a, int) and isinstance(b, int) and b > 0 and abs(a) > 1:
        if (abs(a).bit_length() - 1) * b > MAX_INT_BITS:
            raise ExpressionError(f"integer result of {text!r} would have more than {MAX_INT_BITS} bits",
                                  "write a float base (e.g. 10.0 ** 40) for a large number")
    return a ** b


class Evaluator:
    """Lazily evaluates ``let`` names and top-level symbols, detecting cycles."""

    def __init__(self, symbols: dict[str, tuple[Any, Location, str]], out: Collector):
        self.symbols = symbols            # name -> (raw value, location, key)
        self.out = out                    # a symbol's own error is reported once, at its location
        self.cycles: set[frozenset[str]] = set()
        self.values: dict[str, Any] = {}
        self.failed: set[str] = set()
        self.active: list[str] = []
        self._params: Params | None = None
        self._steps = 0                   # nodes evaluated for the current top-level value
        self._depth = 0                   # nodes being evaluated (the stack)

    def symbol(self, name: str) -> Any:
        if name in self.values:
            return self.values[name]
        if name in self.failed:
            raise UpstreamError(f"{name} has an error")
        if name in self.active:
            members = self.active[self.active.index(name):]
            raise ExpressionError(f"expression cycle: {' -> '.join(members + [name])}",
                                  "a let name cannot depend on itself", frozenset(members))
        if name not in self.symbols:
            if name == "params":
                if self._params is None:
                    self._params = default_params()
                return self._params
            if name in CONSTANTS:
                return CONSTANTS[name]
            known = [*self.symbols, "params", *CONSTANTS, *FUNCTIONS]
            raise ExpressionError(f"unknown name {name!r} in expression",
                                  did_you_mean(name, known) or "names: let entries, start_time, step_size, "
                                  "stop_time, seed, pi, params.<group>.<field>")
        raw = self.symbols[name][0]
        if not self.active:
            self._steps = 0               # the budget is per top-level value, its let names included
        self.active.append(name)
        try:
            value = self.value(raw)
        except UpstreamError:
            self.failed.add(name)
            raise
        except ExpressionError as exc:
            self.failed.add(name)
            if exc.cycle is None or exc.cycle not in self.cycles:   # a -> b -> a is one problem
                where = name
                if exc.cycle is not None:
                    self.cycles.add(exc.cycle)
                    where = next(n for n in self.symbols if n in exc.cycle)   # the first one written
                _, loc, key = self.symbols[where]
                self.out.error(str(exc), loc, key, exc.hint)
            raise UpstreamError(f"{name} has an error") from None
        finally:
            self.active.pop()
        self.values[name] = value
        return value

    def reject(self, name: str) -> None:
        """Mark a symbol whose value was refused (and reported) by the caller: each of
        its uses is then an UpstreamError, not a second report."""
        self.values.pop(name, None)
        self.failed.add(name)

    def value(self, raw: Any) -> Any:
        """A scenario value: a literal as is, ``{ expr = "..." }`` evaluated."""
        if not is_expr(raw):
            return raw
        text = raw["expr"]
        if not isinstance(text, str):
            raise ExpressionError("expr must be a string")
        if len(text) > MAX_TEXT:
            raise ExpressionError(f"expression is {len(text)} characters long; at most {MAX_TEXT}")
        if not self.active:
            self._steps = 0
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ExpressionError(f"syntax error in expression {text!r}: {exc.msg}") from None
        except (RecursionError, MemoryError):
            raise ExpressionError(f"expression {text[:40]!r}... is nested too deeply") from None
        result = self._eval(tree.body, text)
        if isinstance(result, Params):
            raise ExpressionError(f"expression {text!r} gives a parameter group ({result.path}), not a value")
        if isinstance(result, tuple):
            raise ExpressionError(f"expression {text!r} gives a tuple {result!r}, not a scalar; index it")
        return _check_result(result, text)

    def _eval(self, node: ast.AST, text: str) -> Any:
        self._steps += 1
        if self._steps > MAX_STEPS:
            raise ExpressionError(f"expression {text[:40]!r}... takes more than {MAX_STEPS} evaluation steps "
                                  "(with the let names it uses)", "simplify it")
        # the depth counts across let names too: it bounds the Python stack
        if self._depth >= MAX_DEPTH:
            raise ExpressionError(f"expression {text[:40]!r}... is nested more than {MAX_DEPTH} levels deep "
                                  "(with the let names it uses)")
        self._depth += 1
        try:
            return self._node(node, text)
        finally:
            self._depth -= 1

    def _node(self, node: ast.AST, text: str) -> Any:
        if isinstance(node, ast.Constant) and isinstance(node.value, (bool, int, float, str)):
            return _check_result(node.value, text)
        if isinstance(node, ast.Name):
            if node.id in FUNCTIONS:
                raise ExpressionError(f"{node.id} is a function; call it, e.g. {node.id}(x)")
            return self.symbol(node.id)
        if isinstance(node, ast.Attribute):
            base = self._eval(node.value, text)
            if not isinstance(base, Params):
                raise ExpressionError(f"attribute .{node.attr} only works on params groups in {text!r}")
            return base.get(node.attr)
        if isinstance(node, ast.Subscript):
            base = self._eval(node.value, text)
            index = self._eval(node.slice, text)
            if not isinstance(base, tuple) or not isinstance(index, int) or isinstance(index, bool):
                raise ExpressionError(f"only a params tuple can be indexed, by an integer, in {text!r}")
            try:
                return base[index]
            except IndexError:
                raise ExpressionError(f"index {index} out of range in {text!r}") from None
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            a, b = self._eval(node.left, text), self._eval(node.right, text)
            # numbers only, and + of two strings: no sequence repetition or %-formatting
            # (``"x" * 10**9`` would allocate a gigabyte)
            if not ((_is_number(a) and _is_number(b))
                    or (type(node.op) is ast.Add and isinstance(a, str) and isinstance(b, str))):
                raise ExpressionError(f"cannot evaluate {text!r}: unsupported operand types "
                                      f"{type(a).__name__} and {type(b).__name__}",
                                      "arithmetic works on numbers; + also joins two strings")
            try:
                result = _power(a, b, text) if type(node.op) is ast.Pow else _BINOPS[type(node.op)](a, b)
            except ZeroDivisionError as exc:
                raise ExpressionError(f"cannot evaluate {text!r}: {exc}") from None
            except OverflowError:
                raise ExpressionError(f"cannot evaluate {text!r}: the result is too large for a float",
                                      "every value of a scenario is a finite number") from None
            if isinstance(result, complex):
                raise ExpressionError(f"cannot evaluate {text!r}: the result is complex ({result})")
            return _check_result(result, text)
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            operand = self._eval(node.operand, text)
            if not (_is_number(operand) or isinstance(operand, bool)):
                raise ExpressionError(f"cannot evaluate {text!r}: unsupported operand type {type(operand).__name__}")
            return _check_result(_UNARY[type(node.op)](operand), text)
        if isinstance(node, ast.Compare):
            left = self._eval(node.left, text)
            for op, right_node in zip(node.ops, node.comparators):
                right = self._eval(right_node, text)
                if type(op) not in _COMPARE or not ((_is_number(left) and _is_number(right))
                                                    or (isinstance(left, str) and isinstance(right, str))):
                    raise ExpressionError(f"cannot compare in {text!r}: {type(left).__name__} "
                                          f"{type(op).__name__} {type(right).__name__}",
                                          "compare two numbers or two strings with == != < <= > >=")
                if not _COMPARE[type(op)](left, right):
                    return False
                left = right
            return True
        if isinstance(node, ast.BoolOp):
            is_and = isinstance(node.op, ast.And)
            for value_node in node.values:
                value = self._eval(value_node, text)
                if not isinstance(value, bool):
                    raise ExpressionError(f"and/or take true or false in {text!r}, got {value!r}",
                                          "write a comparison, e.g. j > 1 and j < axles")
                if value is not is_and:
                    return value
            return is_and
        if isinstance(node, ast.IfExp):
            test = self._eval(node.test, text)
            if not isinstance(test, bool):
                raise ExpressionError(f"the condition of {text!r} must be true or false, got {test!r}",
                                      "write a comparison, e.g. 'front' if j == 1 else 'inner'")
            return self._eval(node.body if test else node.orelse, text)
        if isinstance(node, ast.JoinedStr):
            parts = []
            for piece in node.values:
                if isinstance(piece, ast.FormattedValue):
                    if piece.conversion != -1 or piece.format_spec is not None:
                        raise ExpressionError(f"an f-string in {text!r} takes plain {{name}} fields, "
                                              "no !r or :format")
                    piece = piece.value
                value = self._eval(piece, text)
                if not (_is_number(value) or isinstance(value, (str, bool))):
                    raise ExpressionError(f"cannot put a {type(value).__name__} into the string of {text!r}")
                parts.append(str(value))
            return _check_result("".join(parts), text)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            if node.func.id not in FUNCTIONS:
                raise ExpressionError(f"unknown function {node.func.id!r}",
                                      did_you_mean(node.func.id, FUNCTIONS)
                                      or f"allowed: {', '.join(sorted(FUNCTIONS))}")
            args = [self._eval(a, text) for a in node.args]
            if node.func.id == "round" and len(args) == 2 and isinstance(args[1], int) and abs(args[1]) > 400:
                raise ExpressionError(f"cannot evaluate {text!r}: round() to more than 400 digits")
            try:
                result = FUNCTIONS[node.func.id](*args)
            except (TypeError, ValueError) as exc:
                raise ExpressionError(f"cannot evaluate {text!r}: {exc}") from None
            except OverflowError:
                raise ExpressionError(f"cannot evaluate {text!r}: the result is too large for a float",
                                      "every value of a scenario is a finite number") from None
            return _check_result(result, text)
        raise ExpressionError(f"unsupported syntax in expression {text!r} ({type(node).__name__}); "
                              "use numbers, names, + - * / // % **, math functions and params.<group>.<field>")
