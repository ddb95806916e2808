"""Model-file expressions held without sympy until a derivation needs them.

Loading, validation, causality and lint only need the *names* an expression
reads and, for a few checks, its value in double precision. The loader
therefore parses the common expressions (numbers, names, ``+ - * / **``,
guards such as ``l >= 1.5``) into a :class:`LightExpr`: Python's :mod:`ast`
checked against a whitelist, no sympy. Its sympy form is built on first use
(``Element.value``, ``Parameter.expr``, ``Guard.expr``... return sympy as
before) by the full whitelist parser of :mod:`bondgraph.expressions` on the
same text, so the derived result is the one the full parser gives.

Notes
-----
The light parser accepts only texts on which the full parser cannot fail and
sympy cannot simplify anything the checks would see (a constant guard, a
name that cancels): each name at most once, at most one number, no zero in
a product or power, no function calls or ``pi``, no powers in guards, names
from the allowed set. Anything else returns None and the caller uses the full
parser, so error messages and edge cases are exactly those of the full
parser. Values computed here (:meth:`LightExpr.evaluate`) serve the checks
(finite, sign); stored parameter values are computed from the sympy form.
"""
from __future__ import annotations

import ast
import keyword
import math
import sys
from collections.abc import Callable, Collection, Mapping
from typing import Any

__all__ = ["LightExpr", "light_number", "light_name", "parse_light", "names_of", "float_of",
           "is_number", "to_sympy", "is_expression"]

_MAX_LENGTH = 2000   # expressions.MAX_LENGTH
_MAX_DEPTH = 60      # expressions.MAX_DEPTH
_MAX_EXPONENT = 10_000
_RESERVED = frozenset({"sqrt", "exp", "log", "sin", "cos", "tan", "sinh", "cosh", "tanh", "atan",
                       "sign", "abs", "min", "max", "atan2", "where", "piecewise", "pi"})


class LightExpr:
    """A checked expression: the names it reads, a float evaluator, sympy on demand.

    Attributes
    ----------
    text : str
        The text, or the number / name it was made from.
    names : frozenset of str
        Names the expression reads.
    number : float or None
        Its value when it is a plain number.
    """

    __slots__ = ("text", "names", "number", "_tree", "_make", "_sympy")

    def __init__(self, text: str, names: frozenset[str], number: float | None,
                 tree: ast.AST | None, make: Callable[[], Any] | int | float | None):
        # ``make`` builds the sympy form; None stands for a name's
        # ``symbol(text)`` and an int or float for that number's sympy form:
        # a closure for each (a function and a cell) was two of the five
        # objects a large model's 10^5 names and numbers cost.
        self.text, self.names, self.number = text, names, number
        self._tree, self._make, self._sympy = tree, make, None

    @property
    def is_number(self) -> bool:
        return self.number is not None

    def sympy(self) -> Any:
        """The sympy expression (built once, by the full whitelist parser)."""
        if self._sympy is None:
            make = self._make
            if make is None:
                self._sympy = _symbol(self.text)
            elif isinstance(make, (int, float)):
                self._sympy = _number(make)
            else:
                self._sympy = make()
        return self._sympy

    def evaluate(self, values: Mapping[str, float]) -> float:
        """Double-precision value, names from ``values``.

        Raises like :func:`bondgraph.expressions.evaluate_float`: KeyError for
        a name without value, ZeroDivisionError, OverflowError, ValueError.
        """
        if self.number is not None:
            return self.number
        tree = self._tree
        if tree is _A_NAME:
            return float(values[self.text])  # _eval of the Name it stands for
        assert tree is not None
        return _eval(tree, values)

    def __repr__(self) -> str:
        return f"LightExpr({self.text!r})"

    def __str__(self) -> str:
        return str(self.sympy())

    def __getstate__(self):
        return (self.text, self.names, self.number, self.sympy())

    def __setstate__(self, state):
        self.text, self.names, self.number, self._sympy = state
        self._tree, self._make = None, (lambda: self._sympy)


def light_number(value: int | float) -> LightExpr:
    """A number, as the loader's ``sympy.Integer`` / ``sympy.Float`` of it."""
    return LightExpr(repr(value), _NO_NAMES, float(value), None, value)


_NO_NAMES: frozenset[str] = frozenset()


def _number(value: int | float) -> Any:
    import sympy

    if isinstance(value, float) and math.isnan(value):
        return sympy.nan
    return sympy.Integer(value) if isinstance(value, int) else sympy.Float(value)


#: The tree of a light name: no ast.Name is made (a large model has ~2 names
#: a stage), evaluate reads the name's value directly.
_A_NAME: Any = object()


def light_name(name: str) -> LightExpr:
    """A name, as :func:`bondgraph.model.symbol` of it."""
    return LightExpr(name, frozenset((name,)), None, _A_NAME, None)


def _symbol(name: str) -> Any:
    # bondgraph.model.symbol, bound on first use: an import statement per
    # call cost more than the memoized symbol itself (a large model makes
    # one per parameter and element value).
    global _symbol
    from .model import symbol as _symbol
    return _symbol(name)


class _NotLight(Exception):
    pass


def parse_light(text: Any, names: Collection[str] | None, *, guard: bool = False,
                location=None, kind: str = "name") -> LightExpr | None:
    """A :class:`LightExpr` for ``text``, or None when the full parser must decide.

    ``names``, ``location`` and ``kind`` are those the full parser
    (:func:`~bondgraph.expressions.parse_expression` / ``parse_guard``) gets;
    the sympy form is built by it with them.
    """
    if not isinstance(text, str) or len(text) > _MAX_LENGTH or names is None:
        return None
    source = text.strip()
    if not source or "\n" in source or "\r" in source:
        return None
    if not guard and source.isascii() and source.isidentifier():
        # The commonest value, a parameter's name: no tree to walk.
        if source in _RESERVED or source not in names or keyword.iskeyword(source):
            return None
        # The full parser gives symbol(source) for an allowed name that is no
        # constant (pi is reserved): built directly, it costs 1/20 of the parse
        # (a third of deriving a 10^4-stage ladder went to these parses).
        return light_name(source)
    if callable(location):  # the loader's lazily made location
        location = location()
    try:
        tree = ast.parse(source, mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError, OverflowError):
        return None
    walker = _Walker(names)
    try:
        if guard:
            walker.boolean(tree, 0, top=True)
        else:
            walker.arith(tree, 0, in_guard=False)
    except (_NotLight, RecursionError):
        return None
    if not walker.seen:
        return None  # a constant ('2', '-3'): the full parser folds it

    return LightExpr(source, frozenset(walker.seen), None, tree,
                     _full_parse(text, names, guard, location, kind))


def _full_parse(text, names, guard, location, kind) -> Callable[[], Any]:
    def make():
        from .expressions import parse_expression, parse_guard

        parse = parse_guard if guard else parse_expression
        return parse(text, names, location=location, kind=kind)

    return make


class _Walker:
    """Checks that a tree is in the light subset; collects the names."""

    def __init__(self, names: Collection[str]):
        self.allowed = names
        self.seen: set[str] = set()
        self.numbers = 0

    def arith(self, node: ast.AST, depth: int, in_guard: bool) -> bool:
        """Walk an arithmetic node; True when it reads a name."""
        if depth > _MAX_DEPTH // 2:
            raise _NotLight
        if isinstance(node, ast.Name):
            n = node.id
            if n in _RESERVED or n in self.seen or n not in self.allowed:
                raise _NotLight
            self.seen.add(n)
            return True
        if isinstance(node, ast.Constant):
            self._literal(node)  # a finite plain number, else the full parser decides
            if node.value == 0:
                raise _NotLight
            if not in_guard:
                self.numbers += 1
                if self.numbers > 1:
                    raise _NotLight
            return False
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            return self.arith(node.operand, depth + 1, in_guard)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                                ast.Div, ast.Pow)):
            if isinstance(node.op, ast.Pow):
                if in_guard:
                    raise _NotLight  # x**2 >= 0 is decided by sympy
                base = node.left
                while isinstance(base, ast.UnaryOp) and isinstance(base.op, ast.UAdd):
                    base = base.operand
                if isinstance(base, ast.Constant) and not isinstance(base.value, bool) \
                        and base.value == 1:
                    raise _NotLight  # sympy folds 1**a to 1: the name is no longer read
                e = node.right
                if isinstance(e, ast.UnaryOp) and isinstance(e.op, (ast.USub, ast.UAdd)):
                    e = e.operand
                if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) \
                        and not isinstance(e.value, bool) and abs(e.value) > _MAX_EXPONENT:
                    raise _NotLight
            a = self.arith(node.left, depth + 1, in_guard)
            b = self.arith(node.right, depth + 1, in_guard)
            if not (a or b):
                raise _NotLight  # a constant sub-expression: the full parser checks it
            return True
        raise _NotLight

    def boolean(self, node: ast.AST, depth: int, top: bool = False) -> None:
        if depth > _MAX_DEPTH // 2:
            raise _NotLight
        if isinstance(node, ast.BoolOp):
            for v in node.values:
                self.boolean(v, depth + 1)
            return
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            self.boolean(node.operand, depth + 1)
            return
        if isinstance(node, ast.Compare):
            if not all(isinstance(op, (ast.Lt, ast.LtE, ast.Gt, ast.GtE)) for op in node.ops):
                raise _NotLight
            terms = [node.left, *node.comparators]
            reads = []
            for t in terms:
                if isinstance(t, ast.Constant):
                    self._literal(t)
                    reads.append(False)
                else:
                    reads.append(self.arith(t, depth + 1, in_guard=True))
            if any(not (reads[i] or reads[i + 1]) for i in range(len(terms) - 1)):
                raise _NotLight  # 1 < 2: constant, the full parser says so
            return
        raise _NotLight

    def _literal(self, node: ast.Constant) -> None:
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _NotLight
        try:
            if not math.isfinite(float(v)) or abs(float(v)) > 1e300:
                raise _NotLight
        except OverflowError:
            raise _NotLight from None


def _eval(node: ast.AST, values: Mapping[str, float]) -> float:
    # Mirrors evaluate_float's steps on the sympy form: sums by fsum (which
    # raises OverflowError on an overflowing sum of finite terms), a / b as
    # a * b**-1, powers by math.pow with 0**negative a ZeroDivisionError.
    if isinstance(node, ast.Name):
        return float(values[node.id])
    if isinstance(node, ast.Constant):
        return float(node.value)  # type: ignore[arg-type]  # numbers only (checked)
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, values)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        a, b = _eval(node.left, values), _eval(node.right, values)
        op = node.op
        if isinstance(op, ast.Add):
            return math.fsum((a, b))
        if isinstance(op, ast.Sub):
            return math.fsum((a, -b))
        if isinstance(op, ast.Mult):
            return a * b
        if isinstance(op, ast.Div):
            if b == 0.0:
                raise ZeroDivisionError("division by zero")
            return a * math.pow(b, -1.0)
        if a == 0.0 and b < 0:
            raise ZeroDivisionError("0 to a negative power")
        return math.pow(a, b)
    raise ValueError(f"cannot evaluate {type(node).__name__}")  # pragma: no cover


# -- helpers over light or sympy expressions ---------------------------------------

def _sympy_basic() -> Any:
    mod = sys.modules.get("sympy")
    return None if mod is None else mod.Basic


def is_expression(x: Any) -> bool:
    """A LightExpr or a sympy object (what a model's expression fields may hold)."""
    if isinstance(x, LightExpr):
        return True
    basic = _sympy_basic()
    return basic is not None and isinstance(x, basic)


def names_of(x: Any) -> frozenset[str]:
    """Names an expression (light or sympy) reads."""
    if isinstance(x, LightExpr):
        return x.names
    return frozenset(s.name for s in x.free_symbols)


def is_number(x: Any) -> bool:
    """A plain number (light or sympy)."""
    if isinstance(x, LightExpr):
        return x.is_number
    return bool(x.is_Number)


def float_of(x: Any, values: Mapping[str, float]) -> float:
    """Double-precision value of a light or sympy expression, names from ``values``."""
    if isinstance(x, LightExpr):
        return x.evaluate(values)
    from .expressions import evaluate_float

    return evaluate_float(x, values)


def to_sympy(x: Any) -> Any:
    """The sympy form of a light expression; anything else unchanged."""
    return x.sympy() if isinstance(x, LightExpr) else x
