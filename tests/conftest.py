"""Shared pytest configuration: headless plotting, repository paths."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS


@pytest.fixture(scope="session")
def paper_model_path() -> Path:
    return MODELS / "dc_motor_pump_tank.yaml"
