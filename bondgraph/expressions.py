"""Whitelist parser for the expressions of model files (text -> sympy).

Model files are data, so their expressions never reach ``eval``,
``sympy.sympify`` or ``parse_expr``. The text is parsed by Python's own
:mod:`ast` module (which only builds a tree, it runs nothing) and every node of
the tree is checked against an explicit whitelist before it is translated to
sympy.

Accepted
--------
* numbers (``2``, ``0.5``, ``1e-3``), names (identifiers), parentheses;
* ``+ - * / **`` and unary ``-``/``+``;
* calls of ``sqrt exp log sin cos tan sinh cosh tanh atan sign abs`` with one
  argument (``log`` is natural), ``min`` and ``max`` with two or more,
  ``atan2(y, x)``, the constant ``pi``;
* conditional values: ``where(cond, a, b)`` (``a`` where ``cond`` holds, else
  ``b``) and ``piecewise(c1, v1, c2, v2, ..., otherwise)`` (the first ``v``
  whose condition holds); a condition is a comparison ``< <= > >=``
  combined with ``and``, ``or``, ``not``;
* in guards: comparisons ``< <= > >=`` (chains such as ``0.8 < l < 1.5``
  too) combined with ``and``, ``or``, ``not``.

Everything else (attributes, subscripts, lambdas, comprehensions, strings,
f-strings, calls of any other name, keyword arguments, ``==``...) is refused
with the column where it starts.

Notes
-----
Constants are bounded: every constant sub-expression is evaluated in double
precision as it is built (:func:`evaluate_float`) and refused if it
overflows, so ``9**9**9`` or ``exp(exp(exp(100)))`` fail in microseconds
instead of making sympy compute a 370-million-digit integer or an
arbitrary-precision exponential. Texts longer than :data:`MAX_LENGTH`
characters or nested deeper than :data:`MAX_DEPTH` are refused too.
"""
from __future__ import annotations

import ast
import difflib
import functools
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ._lazy import lazy_module
from .errors import Location, ModelError, Problem
from .limits import closest
from .model import symbol

if TYPE_CHECKING:
    import sympy
else:  # imported on first use (the light path of loading never needs it)
    sympy = lazy_module("sympy", globals())

__all__ = ["FUNCTIONS", "MULTI_FUNCTIONS", "CONDITIONALS", "CONSTANTS", "RESERVED_NAMES",
           "MAX_LENGTH", "MAX_DEPTH",
           "parse_expression", "parse_guard", "evaluate_float", "lambdify_numpy"]

_FUNCTION_NAMES = ("sqrt", "exp", "log", "sin", "cos", "tan", "sinh", "cosh", "tanh", "atan",
                   "sign", "abs")
_MULTI_NAMES = ("min", "max", "atan2")
#: Conditional values: ``where(cond, a, b)``, ``piecewise(c1, v1, ..., otherwise)``.
CONDITIONALS = ("where", "piecewise")


class _SympyTable(dict):
    """A name -> sympy object table filled on first use (sympy is imported lazily)."""

    def __init__(self, names, build):
        super().__init__((n, None) for n in names)
        self._build = build

    def _fill(self):
        if self._build is not None:
            build, self._build = self._build, None
            self.update(build())

    def __getitem__(self, key):
        self._fill()
        return super().__getitem__(key)

    def get(self, key, default=None):
        self._fill()
        return super().get(key, default)

    def items(self):
        self._fill()
        return super().items()

    def values(self):
        self._fill()
        return super().values()


#: Whitelisted functions of one argument, name -> sympy function.
FUNCTIONS: dict[str, Any] = _SympyTable(_FUNCTION_NAMES, lambda: {
    "sqrt": sympy.sqrt, "exp": sympy.exp, "log": sympy.log, "sin": sympy.sin,
    "cos": sympy.cos, "tan": sympy.tan, "sinh": sympy.sinh, "cosh": sympy.cosh,
    "tanh": sympy.tanh, "atan": sympy.atan, "sign": sympy.sign, "abs": sympy.Abs})
#: Whitelisted functions of several arguments, name -> (sympy function, min, max arguments).
MULTI_FUNCTIONS: dict[str, Any] = _SympyTable(_MULTI_NAMES, lambda: {
    "min": (sympy.Min, 2, None), "max": (sympy.Max, 2, None), "atan2": (sympy.atan2, 2, 2)})


@functools.lru_cache(maxsize=4096)
def _lattice(fn, args):
    # sympy's Min/Max compare every pair of arguments on construction
    # (assumption queries, factor_terms: ~7 ms for max(h1, h0)) and, unlike
    # most sympy constructors, do not cache it; the result depends only on
    # the arguments, so it is built once per distinct call.
    return fn(*args)


#: Whitelisted constants.
CONSTANTS: dict[str, Any] = _SympyTable(("pi",), lambda: {"pi": sympy.pi})
#: Names a model may not use for its own parameters, elements, signals...
RESERVED_NAMES = (frozenset(FUNCTIONS) | frozenset(MULTI_FUNCTIONS) | frozenset(CONDITIONALS)
                  | frozenset(CONSTANTS))

#: Longest expression text accepted (characters).
MAX_LENGTH = 2000
#: Deepest expression tree accepted.
MAX_DEPTH = 60

_LOG10_LIMIT = 300.0

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_CMPOPS: dict[Any, Any] = _SympyTable((ast.Lt, ast.LtE, ast.Gt, ast.GtE), lambda: {
    ast.Lt: sympy.Lt, ast.LtE: sympy.Le, ast.Gt: sympy.Gt, ast.GtE: sympy.Ge})

_REFUSED = {
    ast.Attribute: "attribute access ('.') is not allowed",
    ast.Subscript: "subscripts ('[...]') are not allowed",
    ast.Lambda: "lambda is not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "comprehensions are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.FormattedValue: "f-strings are not allowed",
    ast.List: "lists are not allowed",
    ast.Tuple: "tuples are not allowed",
    ast.Set: "sets are not allowed",
    ast.Dict: "dicts are not allowed",
    ast.IfExp: "conditional expressions are not allowed",
    ast.NamedExpr: "assignments (':=') are not allowed",
    ast.Starred: "'*' unpacking is not allowed",
    ast.Await: "await is not allowed",
    ast.Yield: "yield is not allowed",
    ast.YieldFrom: "yield is not allowed",
    ast.Slice: "slices are not allowed",
}

_ALLOWED_HINT = ("use numbers, names, + - * / **, parentheses, the functions "
                 + " ".join([*FUNCTIONS, *MULTI_FUNCTIONS, *CONDITIONALS]) + " and pi")


class _Refused(Exception):
    def __init__(self, message: str, offset: int, hint: str | None = None):
        self.message, self.offset, self.hint = message, offset, hint


def parse_expression(text: str, names: Collection[str] | None = None, *,
                     location: Location | None = None, kind: str = "name") -> sympy.Expr:
    """Parse an arithmetic expression to sympy.

    Parameters
    ----------
    text : str
        E.g. ``"Cy*rho*g"`` or ``"K1*(y1 - i)"``.
    names : collection of str, optional
        Names the expression may use (each becomes
        :func:`bondgraph.model.symbol`). None accepts any identifier.
    location : Location, optional
        Where ``text`` starts in its file; problem columns are offset from it.
    kind : str
        What the names are, for messages (``"parameter"``...).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ModelError
        Syntax errors, refused constructs, unknown names (all of them) and
        numeric overflow, each located at its column.
    """
    return _memo_parse(text, names, location, kind, False)


def parse_guard(text: str, names: Collection[str] | None = None, *,
                location: Location | None = None, kind: str = "output") -> sympy.Basic:
    """Parse a guard (a condition) to a sympy boolean.

    Same grammar as :func:`parse_expression` plus comparisons ``< <= > >=``
    (chained comparisons become ``And``) and ``and``/``or``/``not``. The result
    is a ``Relational``, ``And``, ``Or`` or ``Not``; a guard that is constant
    (``1 < 2``) or not a condition at all (``l + 1``) is refused.
    """
    return _memo_parse(text, names, location, kind, True)


#: Successful parses by (text, guard): the expression and the names it reads.
#: sympy builds a law like ``K13*Beta*sign(e)*sqrt(abs(e))`` in ~1 ms (its
#: constructors flatten and ask assumptions); model files repeat their laws and
#: guards (every tank's outflow, every valve), and a lint run over many files
#: repeats whole models. The result depends on the text alone -- names become
#: the memoized :func:`bondgraph.model.symbol`, sympy expressions are immutable
#: -- and ``names``, ``location`` and ``kind`` only shape errors, so a hit whose
#: names are all allowed returns the stored expression, and anything else
#: parses again (and reports exactly what a first parse reports).
_MEMO: dict[tuple[str, bool], tuple[Any, frozenset[str]]] = {}
_MEMO_SIZE = 4096


def _memo_parse(text, names, location, kind, guard: bool):
    key = (text, guard) if isinstance(text, str) else None
    hit = _MEMO.get(key) if key is not None else None
    if hit is not None:
        out, used = hit
        if names is None or used.issubset(names):
            return out
    parser = _Parser(text, names, location, kind)
    out = parser.parse(guard=guard)
    if key is not None:
        if len(_MEMO) >= _MEMO_SIZE:
            del _MEMO[next(iter(_MEMO))]
        _MEMO[key] = (out, frozenset(parser.used))
    return out


class _Parser:
    def __init__(self, text, names, location, kind):
        self.text = text
        self.names = (None if names is None else
                      names if isinstance(names, (set, frozenset)) else set(names))
        self.location = location or Location()
        self.kind = kind
        self.problems: list[Problem] = []
        self.used: set[str] = set()   # the names read (their check is per call)

    # -- locations ----------------------------------------------------------
    def _at(self, offset: int) -> Location:
        loc = self.location
        col = None if loc.column is None else loc.column + offset
        return Location(loc.file, loc.line, col)

    def _char_offset(self, node: ast.AST) -> int:
        # ast offsets count UTF-8 bytes; columns count characters.
        lineno, col = getattr(node, "lineno", 1), getattr(node, "col_offset", 0)
        line = self.source.splitlines()[lineno - 1] if lineno > 1 else self.source
        raw = line.encode("utf-8")[:col]
        off = len(raw.decode("utf-8", errors="ignore"))
        return off + (self.lead if lineno == 1 else 0)

    def _fail(self, message: str, offset: int = 0, hint: str | None = _ALLOWED_HINT):
        raise ModelError(Problem(message, self._at(offset), hint=hint, code="M050"))

    # -- entry --------------------------------------------------------------
    def parse(self, guard: bool):
        text = self.text
        if not isinstance(text, str):
            self._fail(f"expected an expression, got {type(text).__name__}")
        if len(text) > MAX_LENGTH:
            self._fail(f"expression longer than {MAX_LENGTH} characters", 0,
                       "split it into intermediate parameters")
        stripped = text.lstrip()
        self.lead = len(text) - len(stripped)
        self.source = stripped.rstrip()
        if not self.source:
            self._fail("empty expression", 0, "write a number or an expression")
        try:
            tree = ast.parse(self.source, mode="eval")
        except SyntaxError as exc:
            off = (exc.offset or 1) - 1 + self.lead if (exc.lineno or 1) == 1 else 0
            msg = (exc.msg or "invalid syntax").split(" (")[0]
            self._fail(f"syntax error in {'guard' if guard else 'expression'} "
                       f"{text.strip()!r}: {msg}", max(off, 0))
        except (ValueError, RecursionError, MemoryError, OverflowError):
            self._fail("expression cannot be parsed (too deep, too long or invalid characters)")
        try:
            out = self._bool(tree.body, 0) if guard else self._arith(tree.body, 0)
        except _Refused as r:
            self._fail(r.message, r.offset, r.hint if r.hint is not None else _ALLOWED_HINT)
        except RecursionError:  # pragma: no cover - MAX_DEPTH stops it first
            self._fail("expression nested too deeply")
        except (TypeError, ValueError, ZeroDivisionError, OverflowError, ArithmeticError) as exc:
            # sympy refuses some well-formed inputs, e.g. comparing with sqrt(-1)
            self._fail(f"invalid {'guard' if guard else 'expression'} {text.strip()!r}: "
                       f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
        if self.problems:
            raise ModelError(self.problems)
        if guard and (out is sympy.true or out is sympy.false):
            self._fail(f"guard {text.strip()!r} is always {'true' if out else 'false'}", 0,
                       "compare an output with a number, e.g. 'l >= 1.5'")
        return out

    # -- arithmetic -----------------------------------------------------------
    def _arith(self, node: ast.AST, depth: int) -> sympy.Expr:
        out = self._arith1(node, depth)
        if not out.free_symbols:
            try:
                if not math.isfinite(evaluate_float(out, {})):
                    raise OverflowError
            except OverflowError:
                raise _Refused("constant out of range (overflows a double)",
                               self._char_offset(node), "keep numbers within +-1e300") from None
            except (ValueError, ZeroDivisionError, TypeError):
                pass  # not real or undefined: reported where a value is needed
        return out

    def _arith1(self, node: ast.AST, depth: int) -> sympy.Expr:
        if depth > MAX_DEPTH:
            raise _Refused(f"expression nested deeper than {MAX_DEPTH} levels",
                           self._char_offset(node), "use intermediate parameters")
        off = self._char_offset(node) if hasattr(node, "col_offset") else 0
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or v is None or v is Ellipsis:
                raise _Refused(f"{v!r} is not a number", off)
            if isinstance(v, int):
                return sympy.Integer(v)
            if isinstance(v, float):
                if not math.isfinite(v):
                    raise _Refused("number is not finite (too large)", off, "use a finite number")
                return sympy.Float(v)
            if isinstance(v, complex):
                raise _Refused("complex numbers are not allowed", off, "values are real")
            raise _Refused("strings are not allowed in expressions", off,
                           "write a number or a name without quotes")
        if isinstance(node, ast.Name):
            return self._name(node.id, off)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self._arith(node.operand, depth + 1)
            if isinstance(node.op, ast.UAdd):
                return self._arith(node.operand, depth + 1)
            if isinstance(node.op, ast.Not):
                raise _Refused("'not' is only allowed in guards", off)
            raise _Refused("operator '~' is not allowed", off)
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                sym = {ast.BitXor: "^", ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@",
                       ast.BitAnd: "&", ast.BitOr: "|", ast.LShift: "<<", ast.RShift: ">>"
                       }.get(type(node.op), "?")
                hint = "use ** for powers" if sym == "^" else _ALLOWED_HINT
                raise _Refused(f"operator '{sym}' is not allowed", off, hint)
            a = self._arith(node.left, depth + 1)
            b = self._arith(node.right, depth + 1)
            if op == "+":
                return a + b
            if op == "-":
                return a - b
            if op == "*":
                return a * b
            if op == "/":
                return a / b
            return self._pow(a, b, off)
        if isinstance(node, ast.Call):
            return self._call(node, off, depth)
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            raise _Refused("comparisons and 'and'/'or' are only allowed in guards", off)
        for cls, message in _REFUSED.items():
            if isinstance(node, cls):
                raise _Refused(message, off)
        raise _Refused(f"{type(node).__name__} is not allowed", off)

    def _name(self, name: str, off: int) -> sympy.Expr:
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in FUNCTIONS or name in MULTI_FUNCTIONS or name in CONDITIONALS:
            raise _Refused(f"function {name!r} used without an argument", off,
                           f"write {name}(...)")
        self.used.add(name)
        if self.names is not None and name not in self.names:
            close = closest(name, self.names)
            if close:
                hint = f"did you mean {close!r}?"
            elif self.names and len(self.names) <= 50:  # sorting per message is O(n log n)
                known = sorted(self.names)
                hint = "known: " + ", ".join(known[:12]) + (", ..." if len(known) > 12 else "")
            elif self.names:
                hint = f"check the spelling, or define the {self.kind} first"
            else:
                hint = f"define the {self.kind} first"
            self.problems.append(Problem(f"unknown {self.kind} {name!r}", self._at(off),
                                         hint=hint, code="M051"))
        return symbol(name)

    def _pow(self, a: sympy.Expr, b: sympy.Expr, off: int) -> sympy.Expr:
        if a.is_Number and b.is_Number:
            try:
                mag = abs(float(b)) * math.log10(abs(a)) if a != 0 else 0.0
            except (OverflowError, ValueError, TypeError):
                mag = math.inf
            if abs(mag) > _LOG10_LIMIT or (a == 0 and b.is_negative):
                raise _Refused("numeric power out of range", off,
                               "powers of numbers must stay within 1e-300..1e300")
        elif b.is_Number and abs(b) > 10_000:
            raise _Refused("exponent too large", off, "exponents must stay within +-10000")
        return a ** b

    def _call(self, node: ast.Call, off: int, depth: int) -> sympy.Expr:
        if not isinstance(node.func, ast.Name):
            for cls, message in _REFUSED.items():
                if isinstance(node.func, cls):
                    raise _Refused(message, off)
            raise _Refused("only the functions of the whitelist may be called", off)
        fname = node.func.id
        known = [*FUNCTIONS, *MULTI_FUNCTIONS, *CONDITIONALS]
        if fname not in known:
            close = difflib.get_close_matches(fname, known, n=1)
            raise _Refused(f"unknown function {fname!r}", off,
                           (f"did you mean {close[0]!r}? " if close else "")
                           + "functions: " + ", ".join(known))
        args = node.args
        if node.keywords:
            if fname in FUNCTIONS:
                raise _Refused(f"{fname}() takes exactly one argument (no keywords)", off)
            raise _Refused(f"{fname}() takes no keyword arguments", off)
        if any(isinstance(a, ast.Starred) for a in args):
            raise _Refused("'*' unpacking is not allowed", off)
        if fname in FUNCTIONS:
            if len(args) != 1:
                raise _Refused(f"{fname}() takes exactly one argument", off)
            return FUNCTIONS[fname](self._arith(args[0], depth + 1))
        if fname in MULTI_FUNCTIONS:
            fn, lo, hi = MULTI_FUNCTIONS[fname]
            if len(args) < lo or (hi is not None and len(args) > hi):
                want = f"exactly {lo}" if hi == lo else f"at least {lo}"
                raise _Refused(f"{fname}() takes {want} arguments", off)
            parts = tuple(self._arith(a, depth + 1) for a in args)
            return _lattice(fn, parts) if fname in ("min", "max") else fn(*parts)
        if fname == "where":
            if len(args) != 3:
                raise _Refused("where() takes three arguments: where(condition, a, b)", off)
            cond = self._condition(args[0], depth + 1)
            a, b = self._arith(args[1], depth + 1), self._arith(args[2], depth + 1)
            return sympy.Piecewise((a, cond), (b, True))
        if len(args) < 3 or len(args) % 2 == 0:
            raise _Refused("piecewise() takes condition/value pairs and a last value: "
                           "piecewise(c1, v1, c2, v2, ..., otherwise)", off)
        pieces = []
        for i in range(0, len(args) - 1, 2):
            pieces.append((self._arith(args[i + 1], depth + 1),
                           self._condition(args[i], depth + 1)))
        pieces.append((self._arith(args[-1], depth + 1), True))
        return sympy.Piecewise(*pieces)

    def _condition(self, node: ast.AST, depth: int) -> sympy.Basic:
        """A condition of ``where``/``piecewise``: the boolean grammar of guards."""
        off = self._char_offset(node) if hasattr(node, "col_offset") else 0
        out = self._bool(node, depth)
        if out is sympy.true or out is sympy.false:
            raise _Refused("the condition is constant", off,
                           "compare a variable with a value, e.g. 'e > 0'")
        return out

    # -- guards -----------------------------------------------------------------
    def _bool(self, node: ast.AST, depth: int) -> sympy.Basic:
        if depth > MAX_DEPTH:
            raise _Refused(f"guard nested deeper than {MAX_DEPTH} levels", 0)
        off = self._char_offset(node) if hasattr(node, "col_offset") else 0
        if isinstance(node, ast.BoolOp):
            parts = [self._bool(v, depth + 1) for v in node.values]
            return sympy.And(*parts) if isinstance(node.op, ast.And) else sympy.Or(*parts)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return sympy.Not(self._bool(node.operand, depth + 1))
        if isinstance(node, ast.Compare):
            terms = [self._arith(node.left, depth + 1)]
            terms += [self._arith(c, depth + 1) for c in node.comparators]
            rels = []
            for i, op in enumerate(node.ops):
                rel = _CMPOPS.get(type(op))
                if rel is None:
                    sym = {ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not",
                           ast.In: "in", ast.NotIn: "not in"}.get(type(op), "?")
                    raise _Refused(f"comparison '{sym}' is not allowed in guards", off,
                                   "use < <= > >= (a guard fires when a signal crosses a level)")
                rels.append(rel(terms[i], terms[i + 1]))
            return sympy.And(*rels)
        if isinstance(node, ast.Constant) and isinstance(node.value, bool):
            raise _Refused(f"guard {node.value!r} is constant", off,
                           "compare an output with a number, e.g. 'l >= 1.5'")
        # Parse as arithmetic first so refused constructs get their own message.
        self._arith(node, depth + 1)
        raise _Refused("a guard must be a comparison such as 'l >= 1.5'", off,
                       "combine comparisons with and / or / not")


_FLOAT_FUNCS: dict[Any, Callable[[float], float]] = _SympyTable((), lambda: {
    sympy.exp: math.exp, sympy.log: math.log, sympy.sin: math.sin, sympy.cos: math.cos,
    sympy.Abs: abs, sympy.tan: math.tan, sympy.sinh: math.sinh, sympy.cosh: math.cosh,
    sympy.tanh: math.tanh, sympy.atan: math.atan, sympy.sign: lambda v: (v > 0) - (v < 0)})


def evaluate_float(expr: sympy.Basic, values: Mapping[str, float]) -> float:
    """Evaluate ``expr`` in double precision, symbols by name from ``values``.

    Unlike ``float(expr.evalf())`` this never switches to arbitrary
    precision, so it is fast and bounded for any expression this module
    builds (sympy may rewrite ``sqrt(x**2)`` as ``Abs(x)``, which is covered).

    Raises
    ------
    OverflowError
        A step overflows.
    ValueError
        A step is not real (``sqrt(-1)``, ``log(0)``), undefined or the
        expression holds something this evaluator does not know.
    KeyError
        A symbol has no value.
    """
    if expr.is_Symbol:
        return float(values[expr.name])
    if expr is sympy.zoo:  # what sympy makes of 1/0
        raise ZeroDivisionError("division by zero")
    if expr.is_Number:
        if expr.is_finite is False or expr is sympy.nan or not expr.is_real:
            raise ValueError(f"{expr} is not a finite real number")
        return float(expr)
    if expr is sympy.pi:
        return math.pi
    if expr is sympy.E:
        return math.e
    args = expr.args
    if expr.is_Add:
        return math.fsum(evaluate_float(a, values) for a in args)
    if expr.is_Mul:
        out = 1.0
        for a in args:
            out *= evaluate_float(a, values)
        return out
    if expr.is_Pow:
        b, e = (evaluate_float(a, values) for a in args)
        if b == 0.0 and e < 0:
            raise ZeroDivisionError("0 to a negative power")
        return math.pow(b, e)
    fn = _FLOAT_FUNCS.get(expr.func)
    if fn is not None and len(args) == 1:
        return fn(evaluate_float(args[0], values))
    if expr.func is sympy.Min:
        return min(evaluate_float(a, values) for a in args)
    if expr.func is sympy.Max:
        return max(evaluate_float(a, values) for a in args)
    if expr.func is sympy.atan2:
        return math.atan2(evaluate_float(args[0], values), evaluate_float(args[1], values))
    if isinstance(expr, sympy.Piecewise):
        for value, cond in args:
            if _truth(cond, values):
                return evaluate_float(value, values)
        raise ValueError("no piece of the piecewise expression holds")
    raise ValueError(f"cannot evaluate {type(expr).__name__} numerically")


def lambdify_numpy(symbols: Sequence[sympy.Symbol], expr: sympy.Basic) -> Callable:
    """``f(vector) -> value`` of ``expr`` over ``symbols`` (numpy), safe for any names.

    ``sympy.lambdify`` binds each symbol's *name* in the generated function, so
    an output named ``greater_equal`` or ``abs`` hid the numpy function of that
    name (``'numpy.float64' object is not callable``); the symbols are replaced
    by dummies first.
    """
    dummies = [sympy.Dummy(f"x{k}") for k in range(len(symbols))]
    body = expr.xreplace(dict(zip(symbols, dummies)))
    return sympy.lambdify([dummies], body, modules="numpy")


_REL_FLOAT: dict[Any, Any] = _SympyTable((), lambda: {
    sympy.StrictLessThan: lambda a, b: a < b, sympy.LessThan: lambda a, b: a <= b,
    sympy.StrictGreaterThan: lambda a, b: a > b, sympy.GreaterThan: lambda a, b: a >= b})


def _truth(cond: sympy.Basic, values: Mapping[str, float]) -> bool:
    """Truth value of a condition of a piecewise expression, in double precision."""
    if cond is sympy.true or cond == True:  # noqa: E712 - sympy's true
        return True
    if cond is sympy.false or cond == False:  # noqa: E712
        return False
    rel = _REL_FLOAT.get(type(cond))
    if rel is not None:
        return rel(evaluate_float(cond.lhs, values), evaluate_float(cond.rhs, values))
    if isinstance(cond, sympy.And):
        return all(_truth(a, values) for a in cond.args)
    if isinstance(cond, sympy.Or):
        return any(_truth(a, values) for a in cond.args)
    if isinstance(cond, sympy.Not):
        return not _truth(cond.args[0], values)
    raise ValueError(f"cannot evaluate the condition {cond}")
