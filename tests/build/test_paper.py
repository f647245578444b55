"""The paper's networks, run through the engine as a user would run them (Figures 7, 10, 13, 16)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finegrain.build.paper import headings, level1_builder, paper, paper_level1, pursue_goal_fragment
from finegrain.build.shipped import shipped_files, stale_files
from finegrain.engine import CompileError, Engine
from finegrain.model import load_fragment, load_network, merge_fragment, network_to_data
from finegrain.resources import networks_dir

from ..strategies import examples

NETWORKS = networks_dir()
K = 15
HEADINGS = headings()
CENTER = HEADINGS.index(0)


def vmt(engine: Engine, lengths, obstacles) -> None:
    engine.set_inputs({f"length.{k}": float(v) for k, v in enumerate(lengths)}
                      | {f"obstacle.{k}": float(v) for k, v in enumerate(obstacles)})


def gradient(engine: Engine, direction_deg: float) -> None:
    engine.set_inputs({f"gradient_field.{k}": float(np.cos(np.radians(h - direction_deg)))
                       for k, h in enumerate(HEADINGS)})


def group(engine: Engine, gid: str) -> np.ndarray:
    return np.array([engine.output(f"{gid}.{k}") for k in range(K)])


def chosen(engine: Engine) -> int:
    out = group(engine, "chosen_turn")
    assert sorted(out.tolist()) == [0.0] * (K - 1) + [1.0], "exactly one CHOSEN TURN unit is 1"
    return int(out.argmax())


# --- files -------------------------------------------------------------------------------


def test_shipped_files_match_the_code():
    assert stale_files() == []
    r = subprocess.run([sys.executable, "-m", "finegrain", "networks", "build", "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr


def test_a_changed_file_is_detected(tmp_path):
    for rel, text in shipped_files().items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert stale_files(tmp_path) == []
    text = (tmp_path / "paper.json").read_text()
    (tmp_path / "paper.json").write_text(text.replace('"weight": 0.4', '"weight": 0.41', 1))
    assert stale_files(tmp_path) == ["paper.json"]


def test_level1_part_of_paper_equals_paper_level1():
    """A new level is added without altering existing ones."""
    level1 = network_to_data(load_network(NETWORKS / "paper_level1.json"))
    both = network_to_data(load_network(NETWORKS / "paper.json"))
    for key in ("behaviors", "groups", "units", "links"):
        assert both[key][: len(level1[key])] == level1[key], key
    added = {b["id"] for b in both["behaviors"][len(level1["behaviors"]):]}
    assert added == {"pursue_goal"}
    assert both["meta"] == level1["meta"]


def test_pursue_goal_fragment_added_to_level1_gives_paper():
    merged = merge_fragment(load_network(NETWORKS / "paper_level1.json"),
                            load_fragment(NETWORKS / "behaviors" / "pursue_goal.json"))
    expected = load_network(NETWORKS / "paper.json")
    for key in ("behaviors", "groups", "units", "links"):
        assert getattr(merged, key) == getattr(expected, key)


def test_names_and_headings_follow_the_contract():
    net = paper()
    assert net.meta["headings_deg"] == list(range(-70, 71, 10))
    behaviors = {b.id: b.level for b in net.behaviors}
    assert behaviors == {"trajectory_selection": 1, "trajectory_speed": 1, "adjust_speed": 1, "pursue_goal": 2}
    groups = {g.id: g.behavior for g in net.groups}
    assert groups == {
        "length": None, "obstacle": None, "movement": "adjust_speed",
        "safe_trajectory": "trajectory_selection", "unsafe_left_neighbor": "trajectory_selection",
        "unsafe_right_neighbor": "trajectory_selection", "safe_path": "trajectory_selection",
        "unsafe_path": "trajectory_selection", "no_safe_path": "trajectory_selection",
        "turn_side": "trajectory_selection", "last_side": "trajectory_selection",
        "pass_left": "trajectory_selection", "pass_right": "trajectory_selection",
        "turn_choices": None, "chosen_turn": None, "chosen_safe_path": "trajectory_speed",
        "chosen_safe_path_value": "trajectory_speed", "safe_speed": "trajectory_speed",
        "turn_speed": "trajectory_speed", "ahead_speed": "trajectory_speed", "speed": "trajectory_speed",
        "gradient_field": "pursue_goal", "follow_gradient": "pursue_goal",
    }
    units = {u.id: u for u in net.units}
    for g in ("length", "obstacle", "safe_trajectory", "turn_choices", "chosen_turn", "gradient_field",
              "follow_gradient"):
        assert [u.id for u in net.group_units(g)] == [f"{g}.{k}" for k in range(K)]
    for uid in ("movement", "chosen_safe_path_value", "safe_speed", "turn_speed", "ahead_speed", "speed"):
        assert units[uid].group == uid
    tags = {u.emitted_tag for u in net.units if u.is_input}
    assert tags == {"length", "obstacle", "movement", "gradient"}
    assert units["turn_choices.3"].update_on == ["length", "obstacle"]
    assert units["chosen_turn.0"].activation == "wta"
    assert units["chosen_safe_path.0"].activation == "product"
    assert all(link.weight < 0 for link in net.links if link.source == "movement")
    moved = {link.target for link in net.links if link.source == "movement"}
    assert moved == {f"safe_trajectory.{k}" for k in range(K)}


@pytest.mark.parametrize("k, span", [(5, 40), (9, 60), (21, 90)])
def test_other_heading_counts_and_spans_work(k, span):
    net = paper(k=k, span_deg=span)
    hs = net.meta["headings_deg"]
    assert len(hs) == k and hs[0] == -span and hs[-1] == span and hs == sorted(hs)
    e = Engine(net)
    lengths = [1.0] * k
    lengths[k // 2] = 0.1
    e.set_inputs({f"length.{i}": v for i, v in enumerate(lengths)} | {f"obstacle.{k // 2}": 1.0}
                 | {f"gradient_field.{i}": 0.0 for i in range(k)})
    e.settle()
    assert sum(e.output(f"chosen_turn.{i}") for i in range(k)) == 1.0
    assert e.output(f"chosen_turn.{k // 2}") == 0.0


# --- Figure 7 and the priority baseline -------------------------------------------------------

B1 = {"A": 1.0, "B": 0.6, "C": -0.5, "D": -0.5, "E": 0.6}  # best A, also likes B and E
B2 = {"A": -0.5, "B": -0.5, "C": -0.5, "D": 1.0, "E": 0.6}  # best D, also likes E


def compromise_choice(arbitration: str, behavior_1_active: bool) -> str:
    e = Engine(load_network(NETWORKS / "compromise.json"), arbitration=arbitration)
    e.set_inputs({f"behavior_1.{c}": (v if behavior_1_active else 0.0) for c, v in B1.items()}
                 | {f"behavior_2.{c}": v for c, v in B2.items()})
    e.settle()
    winners = [c for c in "ABCDE" if e.output(f"chosen.{c}") == 1.0]
    assert len(winners) == 1
    return winners[0]


def test_figure_7_fusion_finds_the_compromise():
    assert compromise_choice("fusion", True) == "E"


def test_figure_5_priority_gives_one_behavior_its_way():
    assert compromise_choice("priority", True) == "A"
    assert compromise_choice("priority", False) == "D"


def test_priority_from_the_cli(tmp_path):
    frames = tmp_path / "frames.json"
    frames.write_text(json.dumps({"frames": [{"inputs": {f"behavior_1.{c}": v for c, v in B1.items()}
                                              | {f"behavior_2.{c}": v for c, v in B2.items()}, "steps": 3}]}))
    outs = {}
    for arb in ("fusion", "priority"):
        r = subprocess.run([sys.executable, "-m", "finegrain", "eval", str(NETWORKS / "compromise.json"), "--frames",
                            str(frames), "--arbitration", arb], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        last = json.loads(r.stdout)["steps"][-1]["outputs"]
        outs[arb] = [c for c in "ABCDE" if last[f"chosen.{c}"] == 1.0]
    assert outs == {"fusion": ["E"], "priority": ["A"]}


def test_priority_needs_a_fusion_group():
    net = load_network(NETWORKS / "examples" / "spec_example.json")
    with pytest.raises(CompileError, match="fusion_group"):
        Engine(net, arbitration="priority")


def test_priority_on_the_vehicle_network_switches_behaviors():
    e = Engine(paper(), arbitration="priority")
    lengths = [1.0] * K
    vmt(e, lengths, [0] * K)
    gradient(e, 40.0)
    e.settle()
    state = e.arbitration_state()
    # Clear ahead: TRAJECTORY SELECTION is quiescent, PURSUE GOAL steers toward +40.
    assert state["commanding"] == "pursue_goal"
    assert HEADINGS[chosen(e)] == 40
    # Blocked straight ahead: TRAJECTORY SELECTION inhibits PURSUE GOAL entirely.
    lengths[CENTER] = 0.1
    obstacles = [0] * K
    obstacles[CENTER] = 1
    vmt(e, lengths, obstacles)
    e.settle()
    assert e.arbitration_state()["commanding"] == "trajectory_selection"
    assert HEADINGS[chosen(e)] != 40


# --- Figure 10 ----------------------------------------------------------------------------------


def test_figure_10_unsafe_neighbor_moves_the_preference_away():
    e = Engine(paper_level1())
    x, y = CENTER + 1, CENTER + 2  # x: left of 0 deg; y: the next heading on the left
    lengths = [0.9] * K
    lengths[CENTER] = 0.2  # 0 deg is short
    lengths[x] = 1.0  # its left neighbor x is the longest
    vmt(e, lengths, [0] * K)
    e.settle()
    st_ = group(e, "safe_trajectory")
    sp = group(e, "safe_path")
    assert st_[x] > st_[y]
    assert sp[y] > sp[x]
    # With positive headings to the left, 0 deg is x's right neighbor: that unit fires.
    assert e.output(f"unsafe_right_neighbor.{x}") > 0
    # y's neighbors are about as long as y (only the mild preference for turning less differs).
    assert e.output(f"unsafe_left_neighbor.{y}") < 0.01 and e.output(f"unsafe_right_neighbor.{y}") == 0


# --- obstacles ----------------------------------------------------------------------------------


@st.composite
def vmts(draw, corridor: bool):
    lengths = draw(st.lists(st.floats(0.0, 1.0), min_size=K, max_size=K))
    obstacles = [float(draw(st.booleans())) if length < 1.0 else 0.0 for length in lengths]
    clear = draw(st.integers(1 if corridor else 0, K - 2 if corridor else K - 1))
    for k in ([clear - 1, clear, clear + 1] if corridor else [clear]):
        lengths[k], obstacles[k] = 1.0, 0.0
    return lengths, obstacles


def _never_drives_at_a_near_obstacle(e: Engine, lengths, obstacles) -> None:
    """A trajectory blocked close by is chosen only when no heading is safe (every SAFE PATH at most 0.05: NO
    SAFE PATH turns round, to a hard turn), and then the vehicle turns in place: SPEED is 0."""
    k = chosen(e)
    if obstacles[k] == 1.0 and lengths[k] < 0.25:
        best = max(e.output(f"safe_path.{j}") for j in range(K))
        assert best <= 0.05 and e.output("speed") == 0.0, (k, lengths[k], best)


@settings(max_examples=examples(200), deadline=None)
@given(vmts(corridor=False), st.floats(0.0, 0.5))
def test_a_near_obstacle_is_never_chosen_while_a_long_clear_heading_exists(case, movement):
    lengths, obstacles = case
    e = Engine(paper_level1())
    vmt(e, lengths, obstacles)
    e.set_input("movement", movement)
    e.settle()
    _never_drives_at_a_near_obstacle(e, lengths, obstacles)


@settings(max_examples=examples(200), deadline=None)
@given(vmts(corridor=True), st.floats(-70, 70))
def test_with_pursue_goal_a_near_obstacle_loses_to_a_clear_corridor(case, goal_deg):
    """Even with the goal straight behind the obstacle, a clear heading whose neighbors are
    clear too wins over a trajectory blocked close by."""
    lengths, obstacles = case
    e = Engine(paper())
    vmt(e, lengths, obstacles)
    gradient(e, goal_deg)
    e.settle()
    _never_drives_at_a_near_obstacle(e, lengths, obstacles)


# --- Figure 13 ----------------------------------------------------------------------------------


def test_figure_13_movement_lowers_speed_but_keeps_the_turn():
    e = Engine(paper_level1())
    lengths = [0.6] * K
    lengths[CENTER + 3] = 0.9
    vmt(e, lengths, [0] * K)
    e.settle()
    turn, choice = group(e, "turn_choices"), group(e, "chosen_turn")
    speed = e.output("speed")
    assert speed > 0.5
    for m in np.arange(0.05, 0.45, 0.05):
        e.set_input("movement", float(m))
        e.settle()
        assert e.output("speed") < speed, m
        speed = e.output("speed")
        assert np.array_equal(group(e, "turn_choices"), turn)
        assert np.array_equal(group(e, "chosen_turn"), choice)


# --- Figure 16 ----------------------------------------------------------------------------------


def test_figure_16_gradient_changes_the_choice_only_with_a_new_vmt():
    e = Engine(paper())
    lengths = [1.0] * K
    vmt(e, lengths, [0] * K)
    gradient(e, -30.0)
    e.settle()
    assert HEADINGS[chosen(e)] == -30
    first = chosen(e)

    gradient(e, 50.0)  # the goal's direction changes while the trajectory is being followed
    e.settle()
    assert chosen(e) == first  # TURN CHOICES is latched: no new LENGTH or OBSTACLE input yet
    e.set_input("movement", 0.2)
    e.settle()
    assert chosen(e) == first

    vmt(e, lengths, [0] * K)  # a new VMT arrives
    e.settle()
    assert HEADINGS[chosen(e)] == 50  # the choice moves toward the gradient, which is safe


def test_figure_16_an_unsafe_gradient_heading_is_not_taken():
    e = Engine(paper())
    lengths, obstacles = [1.0] * K, [0.0] * K
    goal = HEADINGS.index(30)
    lengths[goal], obstacles[goal] = 0.15, 1.0
    vmt(e, lengths, obstacles)
    gradient(e, 30.0)
    e.settle()
    k = chosen(e)
    assert k != goal and abs(HEADINGS[k] - 30) <= 20  # the nearest safe heading toward the goal


# --- levels of competence -------------------------------------------------------------------------


@settings(max_examples=examples(100), deadline=None)
@given(vmts(corridor=False), st.floats(-70, 70), st.floats(0.0, 0.4))
def test_disabling_pursue_goal_gives_exactly_the_level_1_choice(case, goal_deg, movement):
    lengths, obstacles = case
    both = paper()
    off = both.model_copy(update={"behaviors": [b.model_copy(update={"enabled": b.id != "pursue_goal"})
                                                for b in both.behaviors]})
    e_off, e_1 = Engine(off), Engine(paper_level1())
    for e in (e_off, e_1):
        vmt(e, lengths, obstacles)
        e.set_input("movement", movement)
        e.settle()
    gradient(e_off, goal_deg)
    e_off.settle()
    assert chosen(e_off) == chosen(e_1)
    assert e_off.output("speed") == pytest.approx(e_1.output("speed"), abs=1e-12)
    for gid in ("safe_path", "turn_choices"):
        np.testing.assert_allclose(group(e_off, gid), group(e_1, gid), atol=1e-12)


def test_pursue_goal_fragment_carries_the_heading_count():
    frag = pursue_goal_fragment(k=7, span_deg=60)
    assert frag["meta"]["headings_deg"] == [-60, -40, -20, 0, 20, 40, 60]
    merged = merge_fragment(level1_builder(7, 60).build(), frag)
    assert len(merged.group_units("follow_gradient")) == 7
