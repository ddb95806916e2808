"""Registry of decision methods, shared by offline runs and streaming.

A decision method turns the residuals of an :class:`~diagnosis.ObserverBank`
into alarms, isolations, a mode estimate, switches and discrete faults. It is
registered once with an offline driver and a streaming stepper;
:meth:`ObserverBank.run`, :meth:`ObserverBank.stream`, ``hybond diagnose
--method`` and the scenario's ``diagnosis: method:`` all look it up here.

Built in:

* ``"rewind"`` (hybond's own, alias ``"default"``): Table 2 read as a test
  ("no mode explains output j"), switches found by rewinding the observers to
  the best switching instant of a window (:mod:`diagnosis.rewind`);
* ``"paper"``: the reference paper's rules as written
  (:mod:`diagnosis.paper_method`).

Registering a method::

    from diagnosis.methods import DecisionMethod, register_method

    register_method(DecisionMethod(
        name="glr", summary="GLR test on whitened residuals",
        run=run_glr,            # run(bank, t, dt, w, missing, T, *, x0, mode0, options, label)
        stepper=GlrStepper,     # stepper(bank, dt, T, *, mode0, options)
        options=GlrOptions))    # a dataclass of its tuning, or None

The offline driver gets the data as :meth:`ObserverBank.prepare` returns them
(``t`` (N,), ``dt``, ``w = [u, y]`` (N, p + m), ``missing`` (N, m) bool) and
the thresholds ``T`` (M, m); it returns a :class:`~diagnosis.DiagnosisResult`
(``diagnosis.result.build_result`` assembles one) whose ``method`` is
``label``. The stepper is called once per sample by
:class:`~diagnosis.streaming.Stream` (see :class:`Stepper`).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from bondgraph.errors import HybondError
from bondgraph.limits import short_repr

if TYPE_CHECKING:
    import numpy as np

__all__ = ["DecisionMethod", "Stepper", "UnknownMethodError", "register_method", "unregister_method",
           "get_method",
           "method_names", "method_choices", "default_method_name", "DEFAULT_ALIAS"]

#: Name that always means "the default method" (scenario files written
#: before the methods had names keep working).
DEFAULT_ALIAS = "default"


class UnknownMethodError(HybondError, ValueError):
    """A decision method name that is not registered."""


class Stepper(Protocol):
    """Per-sample decisions of a method (streaming).

    Attributes
    ----------
    history : int
        Past samples the method may ask ``window`` for (0: none; then the
        stream keeps no history).
    """

    history: int

    def step(self, k: int, times, r: np.ndarray, z: np.ndarray, sig: np.ndarray,
             X: np.ndarray, w: np.ndarray, window: Callable) -> tuple:
        """Decide at sample ``k``.

        ``times[k]`` is the time of sample ``k``; ``r`` (M, m) the residuals,
        ``z`` (M, m) ``r / T`` with ``inf`` where a measurement is missing,
        ``sig`` (M, m) the sensor signatures, ``X`` (N_o, n) the observer
        states, ``w`` (p + m,) the sample ``[u, y]``; ``window(k0, k1)``
        gives ``(X (L, N_o, n), w (L, q))`` of samples ``k0 .. k1`` (at most
        ``history`` back). Returns ``(alarms (m,) bool, mode index or -1,
        new observer states (N_o, n) or None)``.
        """

    def events(self) -> tuple | None:
        """``(isolated, switches, discrete_faults)`` so far, or None to derive
        isolations (Table 2 matches) and switches (estimate changes) from the
        signatures and estimates."""


@dataclass(frozen=True)
class DecisionMethod:
    """A registered decision method.

    Attributes
    ----------
    name : str
        Canonical name (what ``method_names()`` lists).
    summary : str
        One line: what it does (help texts, docs, campaign tables).
    run : callable
        Offline driver ``run(bank, t, dt, w, missing, T, *, x0, mode0, options,
        label) -> DiagnosisResult``.
    stepper : callable
        ``stepper(bank, dt, T, *, mode0, options) -> Stepper``.
    options : type or None
        Dataclass of the method's tuning (``options=`` of ``bank.run``), with
        a classmethod ``derive(bank, dt, **given)`` when its defaults follow
        from the system; None when the method has no tuning.
    aliases : tuple of str
        Other accepted names.
    """

    name: str
    summary: str
    run: Callable[..., Any]
    stepper: Callable[..., Any]
    options: type | None = None
    aliases: tuple[str, ...] = ()


_REGISTRY: dict[str, DecisionMethod] = {}
_ALIASES: dict[str, str] = {}
_DEFAULT: list[str] = []


def register_method(method: DecisionMethod, *, default: bool = False, replace: bool = False) -> None:
    """Add ``method`` to the registry (``default=True``: it becomes what
    ``"default"`` names).

    Raises
    ------
    ValueError
        The name or an alias is taken (pass ``replace=True`` to replace a
        method of the same name).
    """
    _builtins()
    _add(method, default=default, replace=replace)


def _add(method: DecisionMethod, *, default: bool, replace: bool) -> None:
    names = (method.name, *method.aliases)
    for n in names:
        if n == DEFAULT_ALIAS:
            raise ValueError(f"{DEFAULT_ALIAS!r} is reserved: pass default=True instead")
        owner = _REGISTRY.get(n) and n or _ALIASES.get(n)
        if owner is not None and not (replace and owner == method.name):
            raise ValueError(f"decision method name {n!r} is already registered (by {owner!r})")
    _REGISTRY[method.name] = method
    for a in method.aliases:
        _ALIASES[a] = method.name
    if default or not _DEFAULT:
        _DEFAULT[:] = [method.name]


def unregister_method(name: str) -> None:
    """Remove a registered method (built-ins included) and its aliases."""
    _builtins()
    if name not in _REGISTRY:
        raise UnknownMethodError(f"no decision method {name!r} is registered")
    del _REGISTRY[name]
    for a in [a for a, n in _ALIASES.items() if n == name]:
        del _ALIASES[a]
    if _DEFAULT and _DEFAULT[0] == name:
        _DEFAULT[:] = [next(iter(_REGISTRY))] if _REGISTRY else []


def get_method(name: str | None = None) -> DecisionMethod:
    """The method registered as ``name`` (None or ``"default"``: the default).

    Raises
    ------
    UnknownMethodError
        Naming the registered methods.
    """
    _builtins()
    if name is None or name == DEFAULT_ALIAS:
        return _REGISTRY[_DEFAULT[0]]
    if isinstance(name, str):
        key = _ALIASES.get(name, name)
        if key in _REGISTRY:
            return _REGISTRY[key]
    raise UnknownMethodError(f"method must be one of {', '.join(repr(c) for c in method_choices())}"
                             f", got {short_repr(name)}")


def method_names() -> list[str]:
    """Canonical names of the registered methods, in registration order."""
    _builtins()
    return list(_REGISTRY)


def method_choices() -> list[str]:
    """Every accepted name: canonical names, aliases and ``"default"``."""
    _builtins()
    return [*_REGISTRY, *_ALIASES, DEFAULT_ALIAS]


def default_method_name() -> str:
    """Canonical name of the method ``"default"`` stands for."""
    _builtins()
    return _DEFAULT[0]


def _lazy(module: str, name: str) -> Callable[..., Any]:
    """A callable that imports ``diagnosis.<module>.<name>`` on first call
    (the registry is read by the CLI's argument parser, which must not pay
    for scipy)."""
    def call(*args, **kwargs):
        import importlib

        return getattr(importlib.import_module(f"diagnosis.{module}"), name)(*args, **kwargs)

    call.__qualname__ = call.__name__ = name
    call.__module__ = f"diagnosis.{module}"
    return call


def _builtins() -> None:
    if _REGISTRY:
        return
    from .options import Options
    from .robust_options import RobustOptions

    _add(DecisionMethod(
        name="rewind",
        summary="no mode explains an output -> faulty; switches found by rewinding the observers "
                "to the best switching instant of a window; the automaton as a prior",
        run=_lazy("offline", "run_rewind"), stepper=_lazy("streaming", "RewindStepper"),
        options=Options), default=True, replace=False)
    _add(DecisionMethod(
        name="paper",
        summary="the reference paper's rules: any S_ij fires -> output j faulty; mode by "
                "majority vote of the smallest residuals (V_c > m/2)",
        run=_lazy("paper_method", "run_paper"), stepper=_lazy("paper_method", "PaperStepper")),
        default=False, replace=False)
    _add(DecisionMethod(
        name="robust",
        summary="bounds from the parameter tolerances and the noise (adaptive thresholds, "
                "CUSUM), windowed multiple-model mode tracking, GLR isolation of sensor, "
                "actuator and parameter faults with size estimates (offline)",
        run=_lazy("robust", "run_robust"), stepper=_lazy("robust", "RobustStepper"),
        options=RobustOptions), default=False, replace=False)
