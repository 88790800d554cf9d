from __future__ import annotations

import json
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session")
def published() -> dict:
    return json.loads((DATA / "published_v2.json").read_text())


@pytest.fixture(scope="session")
def published_robustness() -> dict:
    return json.loads((DATA / "pendubot_riccati_robustness.json").read_text())
