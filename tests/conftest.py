"""Shared pytest configuration: headless plotting, repository paths."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

os.environ.setdefault("MPLBACKEND", "Agg")

# Property tests draw the same examples on every run and every machine, so that
# CI tests exactly what was tested here (a random draw once found a law whose
# symbolic inversion ran for hours, on CI only). `HYPOTHESIS_PROFILE=explore`
# draws fresh examples for a hunting run. No per-example deadline: tests check
# correctness, not time (benchmarks measure), and hypothesis's 200 ms default
# fails examples at random on a loaded machine (a sympy product took 767 ms at
# load 15); pytest-timeout still bounds a whole test.
settings.register_profile("deterministic", derandomize=True, database=None, deadline=None)
settings.register_profile("explore")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS


@pytest.fixture(scope="session")
def paper_model_path() -> Path:
    return MODELS / "dc_motor_pump_tank.yaml"
