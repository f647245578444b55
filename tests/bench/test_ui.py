"""``bench ui`` measures what a real viser server sends a real websocket client (no timing asserted)."""

from __future__ import annotations

import pytest

from finegrain.bench import ui
from finegrain.build.random_network import random_network
from finegrain.model import load_network


@pytest.mark.slow
def test_a_frame_reaches_the_client_and_its_bytes_are_counted():
    row = ui.measure(load_network(ui.PAPER), "live", seconds=1.5)
    assert row["frames_drawn"] >= 5
    assert row["frames_received"] >= 1  # the activation circles' updates arrived
    assert row["bytes_per_frame"] > 0 and row["frame_ms_median"] > 0
    assert "fps recv" in ui.format([row])


@pytest.mark.slow
def test_all_change_frames_carry_every_units_circle():
    net = random_network(600, 2400, seed=1)
    row = ui.measure(net, "all change", seconds=1.0)
    # 600 disc and 600 ring scales (float32) a frame at least: every unit changed.
    assert row["frames_received"] >= 1 and row["bytes_per_frame"] > 2 * 600 * 4 * 0.5
