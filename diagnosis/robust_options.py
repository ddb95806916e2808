"""Tuning and the error of the robust decision method (:mod:`diagnosis.robust`), light to import.

The method registry and the campaign specs read this class without paying for
scipy.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from bondgraph.errors import HybondError

__all__ = ["RobustOptions", "RobustError"]


class RobustError(HybondError):
    """Inputs the robust method cannot work with."""


@dataclass
class RobustOptions:
    """Tuning of the robust method; every time is derived from the model when None.

    Attributes
    ----------
    alpha : float
        False-alarm probability per fault-free record (sets the noise factor
        and the CUSUM threshold).
    persistence : int
        Consecutive samples over the bound for an alarm.
    kappa : float
        CUSUM drift, in innovation standard deviations above the mean of
        ``|noise|`` (0.8).
    window : float or None
        Mode-cost window (s); default 3 filter time constants, at least 5 samples.
    settle : float or None
        Detection pause after a switch (s); default 5 filter time constants.
    missed_after : float or None
        A guard holding this long with the residuals staying is a missed
        switch; default 20 filter time constants.
    margin : float
        Bound factor on the first-order uncertainty term (higher-order terms).
    prior : float
        Prior standard deviation of each uncertain parameter, in tolerance
        half-widths, of the windowed mode evidence that checks the mode
        estimate (a stuck switch, a switch the tracker missed;
        :mod:`diagnosis.robust_evidence`); 0 turns that check off.
    models : mapping of mode to bondgraph.StateSpaceModel, optional
        Symbolic models for the parameter sensitivities, when the method runs
        through :meth:`ObserverBank.run` (the bank keeps numbers only);
        without them only the noise bound applies.
    noise : mapping of output to float, optional
        Sensor noise standard deviations.
    tolerance : float, optional
        Relative tolerance on every base parameter (default: as declared).
    parameters : mapping of str to float, optional
        Parameter values of the plant model (a scenario's overrides).
    off : mapping of mode to list of str, optional
        The switched junctions each mode turns off (``model.modes[m].off``):
        a discrete fault then names the junction whose state disagrees with
        the automaton (``switch:<junction>``).
    configurations : mapping of str to bondgraph.StateSpaceModel, optional
        Derived models of the configurations one stuck junction gives that no
        mode declares (:func:`diagnosis.robust_stuck.stuck_configurations`,
        keyed by their canonical names ``"[<junction>=on|off,...]"``): after a
        switch disagreement the modes are tracked under each stuck-switch
        hypothesis with them (:func:`diagnosis.robust_stuck.forced_tracking`);
        without them only the declared modes' configurations are considered.
    """

    alpha: float = 0.01
    persistence: int = 3
    kappa: float = 0.5
    window: float | None = None
    settle: float | None = None
    missed_after: float | None = None
    margin: float = 1.2
    prior: float = 1.0
    models: Mapping | None = None
    noise: Mapping | None = None
    tolerance: float | None = None
    parameters: Mapping | None = None
    off: Mapping | None = None
    configurations: Mapping | None = None

    #: the bounds follow from tolerances and noise: no learnt thresholds
    uses_thresholds = False

    @classmethod
    def option_names(cls) -> list[str]:
        """The fields ``--option k=v`` may set (numbers)."""
        from dataclasses import fields

        return sorted(f.name for f in fields(cls) if f.name not in ("models", "noise", "parameters", "off",
                                                                 "configurations"))

    @classmethod
    def from_scenario(cls, scenario, models: Mapping, options: Mapping | None = None
                      ) -> "RobustOptions":
        """The options ``hybond diagnose --method robust`` uses for a scenario.

        ``models`` are the derived mode models (their parameters carry the
        model file's ``tolerance:`` intervals); the noise levels are the
        scenario's ``noise:``, the parameter values its ``parameters:``;
        ``options`` (``--option k=v``, the scenario's ``diagnosis: options:``)
        set the fields by name.

        Raises
        ------
        ValueError
            For an option that is not a field (one-line reason).
        """
        names = set(cls.option_names())
        given = dict(options or {})
        bad = sorted(k for k in given if k not in names)
        if bad:
            raise ValueError(f"unknown option(s) of the robust method: {', '.join(bad)} "
                             f"(known: {', '.join(sorted(names))})")
        model = getattr(scenario, "model", None)
        modes = getattr(model, "modes", None) or {}
        off = {m: list(getattr(md, "off", ()) or ()) for m, md in modes.items()} or None
        confs = None
        if model is not None and getattr(model, "switches", None):
            from .robust_stuck import stuck_configurations

            first = next(iter(models.values()), None)
            confs = stuck_configurations(model, states=getattr(first, "state_kind", "coenergy")
                                         ) or None
        return cls(models=dict(models), noise=dict(scenario.noise or {}) or None,
                   parameters=dict(scenario.parameters or {}) or None, off=off,
                   configurations=confs, **given)
