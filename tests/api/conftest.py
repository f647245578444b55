"""A REST client on a real runtime of the paper network, paused (the tests step it)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.model import load_network
from finegrain.runtime import Runtime

PAPER = Path(__file__).resolve().parents[2] / "networks" / "paper.json"


@pytest.fixture()
def client():
    rt = Runtime(load_network(PAPER), playing=False)
    with TestClient(create_app(rt), base_url="http://127.0.0.1") as c:
        yield c
