from __future__ import annotations

import json
import os
from pathlib import Path

# Ray clusters the tests start listen on 127.0.0.1 only; without this Ray swaps a 127.0.0.1 address for the
# machine's network address (it reads it when ray is first imported, by EvoTorch or by workbench.distributed)
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
# and without a token: Ray 2.61 may turn token authentication on, and reads the mode once per process
os.environ["RAY_AUTH_MODE"] = "disabled"  # the tests start and stop their own loopback cluster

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
