"""Fault kinds injected into a simulation, and measurement noise.

Three families, each active on the half-open time window ``start <= t < end``
(``end=None``: until the end of the run):

* **sensor faults** on an output (a detector name) change only the *measured*
  signal ``y_measured``; the true outputs, the states and the automaton (whose
  guards read the true outputs) are untouched:
  :class:`SensorBias` (``y + offset``), :class:`SensorDrift`
  (``y + rate (t - start)``), :class:`SensorGain` (``factor y``),
  :class:`SensorStuck` (frozen at a given value, or at the reading of the first
  sample in the window), :class:`SensorDropout` (NaN, or 0 with ``fill="zero"``);
* **actuator faults** on an input (a source or signal name) change the value
  applied to the system, hence everything downstream:
  :class:`ActuatorBias` (``u + offset``), :class:`ActuatorGain` (``factor u``);
* **discrete faults**: :class:`SwitchStuck`, a switched junction held ``on`` or
  ``off`` whatever the automaton's mode says (a valve that does not open). The
  automaton keeps running on the true outputs; the continuous flow uses the
  automaton's mode with that junction forced.

Conventions
-----------
* Order of the measurement chain: ``y_measured = faults(y_true + noise)``, the
  sensor faults applied in list order, each to the result of the previous ones.
  Noise is added first so that a stuck or dropped-out sensor reads a constant,
  and a gain fault scales the noise with the signal, as a faulty sensor does.
* Sensor faults act on the uniform sample grid: a sample at time ``t`` is
  faulty when ``start <= t < end``.
* Actuator and discrete faults act in continuous time: their ``start``/``end``
  are exact break points of the simulation, not rounded to the sample grid.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import Location

__all__ = ["Fault", "SensorFault", "ActuatorFault", "SensorBias", "SensorDrift",
           "SensorGain", "SensorStuck", "SensorDropout", "ActuatorBias", "ActuatorGain",
           "SwitchStuck", "SENSOR_KINDS", "ACTUATOR_KINDS", "apply_sensor_faults",
           "add_noise"]


@dataclass(frozen=True)
class Fault:
    """Base of every fault: a target and a time window ``[start, end)``.

    Attributes
    ----------
    target : str
        Output name (sensor faults), input name (actuator faults) or switched
        junction name (:class:`SwitchStuck`).
    start : float
        Onset time, s.
    end : float or None
        End time, s (excluded); None: until the end of the run.
    """

    target: str
    start: float = 0.0
    end: float | None = None
    location: Location = field(default=Location(), compare=False, repr=False)

    kind = "fault"

    def __post_init__(self) -> None:
        if not math.isfinite(self.start):
            raise ValueError(f"{self.kind} on {self.target!r}: start must be finite")
        if self.end is not None and not self.end > self.start:
            raise ValueError(f"{self.kind} on {self.target!r}: end ({self.end}) must be "
                             f"after start ({self.start})")

    def active(self, t: np.ndarray | float) -> np.ndarray | bool:
        """True where ``start <= t < end``."""
        t = np.asarray(t, dtype=float)
        end = math.inf if self.end is None else self.end
        out = (t >= self.start) & (t < end)
        return bool(out) if out.ndim == 0 else out

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times at which the fault switches on or off."""
        return (self.start,) if self.end is None else (self.start, self.end)

    def describe(self) -> str:
        """One line for plots and reports."""
        window = f"t >= {self.start:g}" if self.end is None else f"{self.start:g} <= t < {self.end:g}"
        return f"{self.kind} on {self.target} ({self._detail()}), {window}"

    def _detail(self) -> str:
        return ""


class SensorFault(Fault):
    """A fault of the sensor that measures output :attr:`target`."""

    def apply(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The faulty reading: ``y`` (one output column over samples ``t``) changed in the window."""
        y = np.array(y, dtype=float, copy=True)
        mask = self.active(t)
        if np.any(mask):
            y[mask] = self._faulty(np.asarray(t, dtype=float)[mask], y[mask], y, mask)
        return y

    def _faulty(self, t, y, full, mask):  # pragma: no cover - abstract
        raise NotImplementedError


class ActuatorFault(Fault):
    """A fault of the actuator behind input :attr:`target` (a source or a signal)."""

    def value(self, u: Any) -> Any:
        """The applied value when the nominal one is ``u`` (a number or an array
        of samples, inside the window)."""
        raise NotImplementedError  # pragma: no cover - abstract


@dataclass(frozen=True)
class SensorBias(SensorFault):
    """Constant offset: ``y + offset``."""

    offset: float = 0.0
    kind = "bias"

    def _faulty(self, t, y, full, mask):
        return y + self.offset

    def _detail(self) -> str:
        return f"offset {self.offset:g}"


@dataclass(frozen=True)
class SensorDrift(SensorFault):
    """Ramp from the onset: ``y + rate (t - start)`` (rate in output units per second)."""

    rate: float = 0.0
    kind = "drift"

    def _faulty(self, t, y, full, mask):
        return y + self.rate * (t - self.start)

    def _detail(self) -> str:
        return f"rate {self.rate:g}/s"


@dataclass(frozen=True)
class SensorGain(SensorFault):
    """Scale error: ``factor y`` (``factor = 1`` is fault-free)."""

    factor: float = 1.0
    kind = "gain"

    def _faulty(self, t, y, full, mask):
        return self.factor * y

    def _detail(self) -> str:
        return f"factor {self.factor:g}"


@dataclass(frozen=True)
class SensorStuck(SensorFault):
    """Frozen reading: ``value``, or (None) the reading of the first sample in the window."""

    value: float | None = None
    kind = "stuck"

    def _faulty(self, t, y, full, mask):
        v = y[0] if self.value is None else self.value
        return np.full_like(y, v)

    def _detail(self) -> str:
        return "at onset value" if self.value is None else f"at {self.value:g}"


@dataclass(frozen=True)
class SensorDropout(SensorFault):
    """Lost signal: the reading is NaN (``fill="nan"``, default) or 0 (``fill="zero"``).

    NaN marks "no measurement" (pandas and matplotlib skip it; consumers must
    handle it); ``zero`` is what many acquisition chains deliver instead.
    """

    fill: str = "nan"
    kind = "dropout"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.fill not in ("nan", "zero"):
            raise ValueError(f"dropout fill must be 'nan' or 'zero', not {self.fill!r}")

    def _faulty(self, t, y, full, mask):
        return np.full_like(y, np.nan if self.fill == "nan" else 0.0)

    def _detail(self) -> str:
        return f"fill {self.fill}"


@dataclass(frozen=True)
class ActuatorBias(ActuatorFault):
    """Offset on the applied input: ``u + offset``."""

    offset: float = 0.0
    kind = "actuator_bias"

    def value(self, u: Any) -> Any:
        return u + self.offset

    def _detail(self) -> str:
        return f"offset {self.offset:g}"


@dataclass(frozen=True)
class ActuatorGain(ActuatorFault):
    """Scale error on the applied input: ``factor u``."""

    factor: float = 1.0
    kind = "actuator_gain"

    def value(self, u: Any) -> Any:
        return self.factor * u

    def _detail(self) -> str:
        return f"factor {self.factor:g}"


@dataclass(frozen=True)
class SwitchStuck(Fault):
    """Switched junction :attr:`target` held ``"on"`` or ``"off"`` in the window."""

    state: str = "off"
    kind = "switch_stuck"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.state not in ("on", "off"):
            raise ValueError(f"switch_stuck state must be 'on' or 'off', not {self.state!r}")

    def _detail(self) -> str:
        return f"stuck {self.state}"


#: Scenario-file ``kind`` -> class, sensor faults.
SENSOR_KINDS: dict[str, type[SensorFault]] = {
    "bias": SensorBias, "drift": SensorDrift, "gain": SensorGain,
    "stuck": SensorStuck, "dropout": SensorDropout}
#: Scenario-file ``kind`` -> class, actuator faults.
ACTUATOR_KINDS: dict[str, type[ActuatorFault]] = {"bias": ActuatorBias, "gain": ActuatorGain}


def add_noise(y: np.ndarray, output_names: Sequence[str], std: Mapping[str, float],
              rng: np.random.Generator) -> np.ndarray:
    """``y`` (n, ny) plus zero-mean gaussian noise of ``std[name]`` on each named column.

    Columns with a positive std are drawn in ``output_names`` order from
    ``rng``: the same seed and the same noise settings give the same samples.
    """
    out = np.array(y, dtype=float, copy=True)
    for j, name in enumerate(output_names):
        s = float(std.get(name, 0.0))
        if s > 0:
            out[:, j] += rng.normal(0.0, s, size=out.shape[0])
    return out


def apply_sensor_faults(t: np.ndarray, y: np.ndarray, output_names: Sequence[str],
                        faults: Sequence[Fault]) -> np.ndarray:
    """``y`` (n, ny) with the sensor faults among ``faults`` applied in order."""
    out = np.array(y, dtype=float, copy=True)
    index = {n: j for j, n in enumerate(output_names)}
    for f in faults:
        if isinstance(f, SensorFault):
            j = index[f.target]
            out[:, j] = f.apply(t, out[:, j])
    return out
