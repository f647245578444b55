"""Autosave: the running network written every few changes, and once more at stop if a change is unsaved."""

from __future__ import annotations

import pytest

from finegrain.model import NetworkStore, Unit, load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.runtime.autosave import Autosaver
from finegrain.runtime.edits import AddUnit
from tests.waiting import until


@pytest.fixture()
def runtime(tmp_path):
    rt = Runtime(load_network(default_network()), playing=False, store=NetworkStore(tmp_path)).start()
    yield rt
    rt.stop()


def test_autosave_every_few_changes_and_at_stop(runtime, tmp_path):
    saver = Autosaver(runtime, "autosave/paper.json", every=3, poll_s=0.05).start()
    path = tmp_path / "autosave" / "paper.json"
    for k in range(3):
        runtime.apply(AddUnit(unit=Unit(id=f"extra{k}")))
    assert until(path.exists, 5)
    assert "extra2" in {u.id for u in load_network(path).units}
    runtime.undo()
    saver.stop()  # one change not saved yet: saved at stop
    assert "extra2" not in {u.id for u in load_network(path).units} and saver.saves == 2
