"""The timeline on a real viser server and a real runtime: scrubbing shows recorded ticks and steps through
the UI's own draw, pauses the run and says so; keys, going back, back to live, slow motion, the strip."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import viser

from finegrain.bench.clients import free_port
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.ui import keys
from finegrain.ui.scene import LiveView
from finegrain.ui.timeline import strip_html, trail_of


@pytest.fixture
def live():
    runtime = Runtime(load_network(default_network()), playing=False)  # commands run here: no thread
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    view = LiveView(server, runtime)  # frames drawn below, by the test
    yield view, runtime
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def _frame(view: LiveView):
    v = view.timeline.view()
    snap = view.runtime.snapshot() if v.snapshot is None else v.snapshot
    view.draw(snap, replaying=v.snapshot is not None, trail=v.trail)
    return snap


def test_scrubbing_draws_the_recorded_tick_and_pauses(live):
    view, rt = live
    rt.single_step(60)
    rt.play()
    t = view.timeline
    t.show(25)
    assert not rt.snapshot().playing  # scrubbing paused the run
    snap = _frame(view)
    assert snap.tick == 25 and snap.pose == rt.recorder.get(25).pose
    assert "replaying tick 25" in t.indicator.content and "paused" in t.indicator.content
    assert t.tick_slider.value == 25 and t.tick_slider.max == 60
    # The network view shows the recorded outputs: disc sizes from the recorded tick.
    o = rt.recorder.get(25).outputs.astype(np.float64)
    from finegrain.ui.network_view import RADIUS, SCALE, STEPS

    shown = SCALE * RADIUS / STEPS * np.round(STEPS * np.clip(np.abs(o), 0, 1))  # sizes are quantized
    assert np.allclose(view.network._disc.batched_scales[:o.size], np.where(o > 0, shown, 0), atol=1e-6)
    assert len(view.field._trail_xy) >= 2 and view.field._trail_xy[-1] == pytest.approx(snap.pose[:2], abs=0.5)
    t.move(-1)
    assert _frame(view).tick == 24
    t.move(-1000)
    assert _frame(view).tick == 0
    t.go_live()
    assert _frame(view).tick == 60 and "**live**" in t.indicator.content


def test_scrubbing_draws_the_recorded_ticks_decision_and_inspector_reads_its_last_update(live):
    view, rt = live
    rt.single_step(25)
    live_out = rt.explain()
    rt.single_step(30)
    view.timeline.show(25)
    d = view.decision
    d.draw(_frame(view), text=True)  # the text as the frame thread writes it a few times a second
    assert d.last is not None and d.last["tick"] == 25 and "**tick 25**" in d.text
    keep = ("votes", "total", "winner", "updated_tick")
    assert [{k: h[k] for k in keep} for h in d.last["headings"]] == \
        [{k: h[k] for k in keep} for h in live_out["headings"]]
    assert d.last["without"] == live_out["without"] and "not kept" not in d.text
    snap = rt.recorded_snapshot(25)  # what the inspector reads: held since the VMT's update, at tick 21
    from finegrain.runtime import update_state

    assert update_state(snap, "turn_choices.7").startswith("holding since step") and ", tick 21;" in \
        update_state(snap, "turn_choices.7")
    view.timeline.show(25)
    view.timeline.show_step(1)  # inside the tick, each step's own state
    assert _frame(view).updated_at.shape == snap.updated_at.shape


def test_network_steps_of_a_tick_and_going_back(live):
    view, rt = live
    rt.single_step(40)
    t = view.timeline
    t.show(21)
    t.show_step(1)
    snap = _frame(view)
    steps = rt.recorded_steps(21)
    assert snap.tags == {u: v["tags"] for u, v in steps[1]["units"].items() if v["tags"]}
    assert any(u.startswith("safe_trajectory.") for u in snap.tags)
    assert "network step 1 of" in t.indicator.content
    t.move_step(-5)  # back past step 0: the end of the tick before
    assert (t.shown_tick, t.shown_step) == (20, rt.recorder.get(20).steps)
    t.resume()
    assert t.shown_tick is None and rt.snapshot().tick == 20 and rt.recording()["last_tick"] == 20
    _frame(view)
    assert "live**, tick 20 (paused" in t.indicator.content


def test_keys_play_pause_and_slow_motion(live):
    view, rt = live
    rt.single_step(50)
    t = view.timeline
    labels = {c.label: c for c in t.commands}
    assert {"Back one tick", "Forward one tick", "Back one second", "Forward one second"} == set(labels)
    assert any(k.action == "play_pause" and k.hotkey == "space" for k in keys.KEYS)  # Space: the page's, below
    t.move(-20)  # shift+left from live: one second back from the last tick
    assert t.shown_tick == 30
    t.play_pause()  # while replaying: live, playing
    assert t.shown_tick is None and rt.snapshot().playing
    t.play_pause()
    assert not rt.snapshot().playing
    t.set_slow(True)
    assert rt.snapshot().speed_factor == 0.1
    rt.play()
    snap = _frame(view)
    assert snap.tick == 50 and snap.step <= rt.recorder.get(50).step_total  # a step of the last tick
    t.set_slow(False)
    assert rt.snapshot().speed_factor == 1.0


def test_the_strip_and_the_trail():
    marks = [{"tick": 0, "kind": "vmt", "text": ""}, {"tick": 5, "kind": "edit", "text": ""},
             {"tick": 5, "kind": "edit", "text": ""}, {"tick": 10, "kind": "collision", "text": ""}]
    html = strip_html(marks, 0, 10, 5)
    assert html.count("title='edit'") == 1 and "title='collision'" in html and "left:100.00%" in html
    pts = trail_of(np.array([0.0, 0.1, 0.6, 2.0]), np.zeros(4))
    assert pts == [(0.0, 0.0), (0.6, 0.0), (2.0, 0.0)]
