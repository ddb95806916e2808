"""The offline driver's chunk schedule (``diagnosis.offline._span``): speed only.

The rewind method filters a record in chunks, each sized to end shortly
after the next expected switch; the rows of a chunk after a switch are
filtered again from the hand-over. Whatever the chunking, the residuals,
the switch tests and every decision must be the same: checked here against
two other schedules (the session-15 one, sized on the mode's last segment
plus 128 samples, and fixed short chunks) on noisy records of three plants.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import diagnosis.offline as offline
from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario
from _diag_systems import SCEN


def _last_plus_128(lengths, offset, seg):
    # session 15's schedule: the mode's last segment + 128 for the first chunk
    first = max(offline.FIRST, lengths[-1] + 128) if seg == 0 and lengths else offline.FIRST
    return min(offline.CHUNK, first << seg)


def _fixed(lengths, offset, seg):
    return 37                   # short, odd: boundaries everywhere, none at a switch


def _outcome(res):
    return (res.residuals.tobytes(), res.alarms.tobytes(), res.signatures.tobytes(),
            np.asarray(res.mode_votes).tobytes(), repr(res.switches), repr(res.isolated),
            [str(d) for d in res.discrete_faults], list(map(str, res.mode_estimate)),
            list(map(str, res.mode_estimate_causal)))


@pytest.mark.parametrize("name, scale", [("buck_noise", 2.0), ("two_tanks_noise", 3.0),
                                         ("paper_bias_l_short", 1.0)])
def test_the_chunk_schedule_changes_no_bit(name, scale, monkeypatch):
    if name == "paper_bias_l_short":
        sc = load_scenario(SCEN / "paper_noise_bias_l.yaml")
        sc = dataclasses.replace(sc, t_end=sc.t_end * 0.5)
    else:
        sc = load_scenario(SCEN / f"{name}.yaml")
        sc = dataclasses.replace(sc, t_end=sc.t_end * scale)
    runs = []
    spans: list = []
    orig = offline._span

    def counted(lengths, offset, seg):
        n = orig(lengths, offset, seg)
        spans.append((bool(lengths), n))
        return n

    n_switches = []
    for schedule in (counted, _last_plus_128, _fixed):
        monkeypatch.setattr(offline, "_span", schedule)
        res = diagnose_scenario(sc).result
        runs.append(_outcome(res))
        n_switches.append(len(res.switches))
    # the buck switches many times, so chunks end at switches and segment lengths
    # are known; the other records switch at least once
    assert min(n_switches) > (20 if name == "buck_noise" else 0)
    assert runs[0] == runs[1] == runs[2]
    # the schedule did size chunks on known segment lengths here
    assert any(known and n != offline.FIRST for known, n in spans)


def test_span_ends_a_margin_after_the_shortest_length_ahead():
    span = offline._span
    # no length known: doubling from FIRST
    assert [span((), 0, s) for s in range(3)] == [offline.FIRST, 2 * offline.FIRST,
                                                  4 * offline.FIRST]
    # a regular stay of 143 samples: one chunk of 143 + 16 + 8
    assert span([143, 144, 143], 0, 0) == 143 + 8 + 16
    # a mode with short and long stays: the short one first, then the long one
    assert span([2574, 43, 2591], 0, 0) == offline.SPAN_MIN          # 43 + 2 + 16 < 64
    assert span([2574, 43, 2591], 64, 1) == 2574 + 160 + 16 - 64
    # past every known length: doubling again
    assert span([143], 200, 2) == 4 * offline.FIRST
    assert span([10 ** 6], 0, 0) == offline.CHUNK
