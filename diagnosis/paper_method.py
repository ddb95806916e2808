"""The reference paper's decision rules as written (``method="paper"``).

Detection: output ``j`` is faulty at ``k`` when any ``S_ij`` fires (section
4.2, "If |r_ij(t)| > T_ij, S_ij = 1, the output j is faulty"); isolation:
first time the signature matches column ``j`` of Table 2; mode (section
4.3): per output the mode of the smallest ``|r_ij|``, active mode ``S_c`` if
``V_c > m/2``, else the "fault mode" (None). The bank runs free (no observer
is ever reset).

References
----------
A. Abboudi, F. Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
Mechatronic Systems", JESA 54(5), 2021, sections 4.2-4.3.
"""
from __future__ import annotations

from .decision import paper_mode_identification, paper_mode_votes, sensor_signatures
from .result import DiagnosisResult, build_result

__all__ = ["run_paper", "PaperStepper"]


def run_paper(bank, t, dt, w, missing, T, *, x0=None, mode0=None, options=None,
              label: str = "paper") -> DiagnosisResult:
    """The paper's rules on the free-running bank over a whole record.

    ``mode0`` and ``options`` are accepted for the common signature and
    ignored: the rules have no state and no tuning.
    """
    r, _ = bank.blocks(dt).run(bank.initial_states(x0), w)
    R = bank.to_grid(r)
    sig = sensor_signatures(R, T)
    if missing is not None:
        sig |= missing[:, None, :] & bank.monitored[None]
    alarms = sig.any(axis=1)
    votes = paper_mode_votes(R)
    est = paper_mode_identification(votes)
    return build_result(bank, t, R, T, alarms, est, label, sig, votes)


class PaperStepper:
    """The paper's rules, one sample at a time (no history, no resets)."""

    history = 0

    def __init__(self, bank, dt, T, *, mode0=None, options=None):
        pass

    def step(self, k, times, r, z, sig, X, w, window):
        alarm = sig.any(axis=0)
        est = int(paper_mode_identification(paper_mode_votes(r[None]))[0])
        return alarm, est, None

    def events(self):
        return None
