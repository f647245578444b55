"""The levels of competence of finegrain/build/paper.py, and paper tests that fail on a mutated network.

Each property is a function of a network, checked over a seeded batch of VMTs: it holds on the shipped
network and fails on each mutant (the latch removed, the vetoes removed, ...), so a test that passes
whatever the network is would show here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finegrain.build.paper import escape_fragment, headings, paper, paper_level1, paper_level3, pursue_goal_fragment
from finegrain.engine import Engine
from finegrain.model import Network, load_fragment, load_network, merge_fragment, network_to_data, validate_network

NETWORKS = Path(__file__).resolve().parents[2] / "networks"
HEADINGS = np.array(headings(), dtype=float)
K = len(HEADINGS)


def _key(kind: str, obj: dict) -> tuple:
    return (obj["source"], obj["target"]) if kind == "links" else (obj["id"],)


def _objects(data: dict, kind: str) -> dict[tuple, dict]:
    return {_key(kind, o): o for o in data[kind]}


# --- levels are added without changing the ones below ------------------------------------------------


@pytest.mark.parametrize("lower, upper, added", [
    ("paper_level1.json", "paper.json", {"pursue_goal"}),
    ("paper_level1.json", "paper_level3.json", {"pursue_goal", "escape"}),
    ("paper.json", "paper_level3.json", {"escape"}),
])
def test_every_object_of_the_lower_levels_is_unchanged_field_by_field(lower, upper, added):
    low = network_to_data(load_network(NETWORKS / lower))
    up = network_to_data(load_network(NETWORKS / upper))
    for kind in ("behaviors", "groups", "units", "links"):
        ups = _objects(up, kind)
        for key, obj in _objects(low, kind).items():
            assert key in ups, f"{upper} lacks {kind} {key} of {lower}"
            assert ups[key] == obj, f"{kind} {key} differs between {lower} and {upper}"
    assert {b["id"] for b in up["behaviors"]} - {b["id"] for b in low["behaviors"]} == added
    assert up["meta"] == low["meta"]
    # What the upper level adds are its own objects and links; no link of it starts at... anything but
    # its own units and the lower levels' outputs, and none ends in the lower levels' inputs.
    lower_inputs = {u["id"] for u in low["units"] if u.get("kind") == "input"}
    assert not {link["target"] for link in up["links"]} & lower_inputs


def test_the_fragments_merged_live_give_the_shipped_networks():
    level1 = load_network(NETWORKS / "paper_level1.json")
    both = merge_fragment(level1, load_fragment(NETWORKS / "behaviors" / "pursue_goal.json"))
    three = merge_fragment(both, load_fragment(NETWORKS / "behaviors" / "escape.json"))
    for merged, name in ((both, "paper.json"), (three, "paper_level3.json")):
        expected = load_network(NETWORKS / name)
        for kind in ("behaviors", "groups", "units", "links"):
            assert getattr(merged, kind) == getattr(expected, kind), (name, kind)
    assert escape_fragment()["meta"]["headings_deg"] == pursue_goal_fragment()["meta"]["headings_deg"]


# --- mutants -------------------------------------------------------------------------------------------


def _mutant(net: Network, units=None, drop_links=None) -> Network:
    data = network_to_data(net)
    for u in data["units"]:
        if units is not None:
            units(u)
    if drop_links is not None:
        data["links"] = [link for link in data["links"] if not drop_links(link)]
    return validate_network(data)


def no_latch(net: Network) -> Network:
    """TURN CHOICES updated on every input, MOVEMENT included (the paper's latch removed)."""
    return _mutant(net, units=lambda u: u.pop("update_on", None) if u["id"].startswith("turn_choices.") else None)


def no_vetoes(net: Network) -> Network:
    """SAFE TRAJECTORY without its -1 for a trajectory blocked close by, and no UNSAFE PATH votes."""
    def plain(u):
        if u["id"].startswith("safe_trajectory."):
            u.pop("output", None)
    return _mutant(net, units=plain, drop_links=lambda link: link["source"].startswith("unsafe_path."))


def no_unsafe_path(net: Network) -> Network:
    return _mutant(net, drop_links=lambda link: link["source"].startswith("unsafe_path."))


def no_neighbor_cap(net: Network) -> Network:
    """UNSAFE ... NEIGHBOR unbounded (relu): two blocked neighbors cancel a clear heading again."""
    def relu(u):
        if u["id"].startswith("unsafe_"):
            if u["id"].startswith("unsafe_path"):
                return
            u["output"] = {"fn": "relu"}
    return _mutant(net, units=relu)


# --- seeded VMTs ----------------------------------------------------------------------------------------


def _vmts(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        blocked = rng.random(K) < 0.6
        lengths = np.where(blocked, rng.uniform(0.05, 0.9, K), 1.0)
        # Obstacles come in runs (a rock covers neighboring headings).
        lengths = np.minimum(lengths, np.roll(lengths, 1) + rng.uniform(0, 0.2, K))
        blocked = lengths < 1.0
        yield lengths, blocked.astype(float), float(rng.uniform(-70, 70))


def _settle(e: Engine, lengths, obstacles, goal_deg: float | None = None, movement: float = 0.0) -> None:
    e.set_inputs({f"length.{k}": float(v) for k, v in enumerate(lengths)}
                 | {f"obstacle.{k}": float(v) for k, v in enumerate(obstacles)} | {"movement": movement})
    if goal_deg is not None and "gradient_field.0" in e.compiled.index:
        e.set_inputs({f"gradient_field.{k}": float(np.cos(np.radians(h - goal_deg))) for k, h in enumerate(HEADINGS)})
    e.settle()


def _group(e: Engine, gid: str) -> np.ndarray:
    return np.array([e.output(f"{gid}.{k}") for k in range(K)])


def choice_holds_while_moving(net: Network, seed: int = 13, n: int = 60) -> tuple[bool, int]:
    """Figure 13: after a VMT, MOVEMENT rising to 0.4 lowers SPEED but never changes CHOSEN TURN.
    Returns (held in every case, cases where it flipped)."""
    flips = 0
    for lengths, obstacles, goal in _vmts(seed, n):
        e = Engine(net)
        _settle(e, lengths, obstacles, goal)
        first = int(_group(e, "chosen_turn").argmax())
        for m in np.arange(0.05, 0.45, 0.05):
            e.set_input("movement", float(m))
            e.settle()
            if int(_group(e, "chosen_turn").argmax()) != first:
                flips += 1
                break
    return flips == 0, flips


def never_chooses_a_near_obstacle_with_a_way_open(net: Network, seed: int = 5, n: int = 300) -> tuple[bool, int]:
    """The veto: with the goal anywhere, a trajectory blocked within a quarter of the range is never
    chosen while some heading has a SAFE PATH above 0.2 under the shipped network."""
    bad = 0
    reference = paper()
    for lengths, obstacles, goal in _vmts(seed, n):
        ref = Engine(reference)
        _settle(ref, lengths, obstacles, goal)
        if _group(ref, "safe_path").max() <= 0.2:
            continue
        e = Engine(net)
        _settle(e, lengths, obstacles, goal)
        k = int(_group(e, "chosen_turn").argmax())
        bad += bool(obstacles[k] and lengths[k] < 0.25)
    return bad == 0, bad


def chosen_path_is_safe_when_one_is(net: Network, seed: int = 7, n: int = 300) -> tuple[bool, int]:
    """No freeze: the chosen heading's SAFE PATH is above 0.05 (SAFE SPEED at least the creep) whenever
    some heading's is above 0.2. (SPEED itself may be 0 for a moment: AHEAD SPEED turns the vehicle in
    place first when an obstacle is close ahead.)"""
    bad = 0
    for lengths, obstacles, goal in _vmts(seed, n):
        e = Engine(net)
        _settle(e, lengths, obstacles, goal)
        sp = _group(e, "safe_path")
        if sp.max() > 0.2:
            k = int(_group(e, "chosen_turn").argmax())
            bad += bool(sp[k] <= 0.05 or e.output("safe_speed") < 0.15)
    return bad == 0, bad


def test_figure_13_the_latch_holds_the_choice_and_without_it_the_choice_flips():
    held, flips = choice_holds_while_moving(paper())
    assert held, f"{flips} choices changed with MOVEMENT alone"
    held, flips = choice_holds_while_moving(no_latch(paper()))
    assert not held and flips >= 3, "without the latch MOVEMENT should change some choices"


def test_figure_13_the_same_vmt_shows_both():
    """One case drawn out: a wall 9 m ahead across the fan, the goal straight ahead. Moving 2 m makes
    every heading unsafe: latched, the vehicle keeps its choice and slows to a stop; unlatched, the
    choice jumps to a hard turn as it moves (NO SAFE PATH)."""
    lengths, obstacles = np.full(K, 0.45), np.ones(K)
    latched, unlatched = Engine(paper()), Engine(no_latch(paper()))
    for e in (latched, unlatched):
        _settle(e, lengths, obstacles, goal_deg=0.0)
        assert HEADINGS[int(_group(e, "chosen_turn").argmax())] == 0
    speeds = [latched.output("speed")]
    for e in (latched, unlatched):
        e.set_input("movement", 0.1)
        e.settle()
    speeds.append(latched.output("speed"))
    assert HEADINGS[int(_group(latched, "chosen_turn").argmax())] == 0 and speeds[1] < speeds[0]
    assert HEADINGS[int(_group(unlatched, "chosen_turn").argmax())] != 0


def test_the_vetoes_keep_a_near_obstacle_from_being_chosen_and_without_them_it_is():
    ok, bad = never_chooses_a_near_obstacle_with_a_way_open(paper())
    assert ok, f"{bad} near obstacles chosen"
    ok, bad = never_chooses_a_near_obstacle_with_a_way_open(no_vetoes(paper()))
    assert not ok, "without the vetoes a near obstacle toward the goal should win sometimes"


def test_a_heading_without_a_safe_path_is_not_chosen_while_one_has_and_the_mutants_freeze():
    for net in (paper_level1(), paper(), paper_level3()):
        ok, bad = chosen_path_is_safe_when_one_is(net)
        assert ok, f"{net.name}: {bad} choices with no safe path"
    ok, bad = chosen_path_is_safe_when_one_is(no_unsafe_path(paper()))
    assert not ok, "without UNSAFE PATH the freeze should come back"


def test_a_clear_gap_between_blocked_neighbors_stays_open_and_uncapped_penalties_close_it():
    """The issue's freeze: a clear 20 m trajectory through a gap whose neighbors are both blocked close by.
    Capped, the two penalties leave it a SAFE PATH of 0.4 and it is taken at speed; uncapped they cancel it."""
    lengths, obstacles = np.full(K, 0.1), np.ones(K)
    gap = K // 2 + 2
    lengths[gap], obstacles[gap] = 1.0, 0.0
    for net, open_ in ((paper(), True), (no_neighbor_cap(paper()), False)):
        e = Engine(net)
        _settle(e, lengths, obstacles, goal_deg=float(HEADINGS[gap]))
        sp = _group(e, "safe_path")[gap]
        if open_:
            assert sp == pytest.approx(1.0 - 0.04 / 7 * 2 - 0.6, abs=0.02)
            assert int(_group(e, "chosen_turn").argmax()) == gap and e.output("safe_speed") > 0.3
        else:
            assert sp <= 0.05 and e.output("safe_speed") == 0.0


# --- level 1 keeps turning the way it turned ------------------------------------------------------------


def _ahead_blocked(left: float, right: float) -> tuple[np.ndarray, np.ndarray]:
    """A rock dead ahead (0 and +-10 degrees blocked at 2 m), the left half clear to ``left`` of the range
    and the right half to ``right`` (blocked there when below 1)."""
    lengths = np.where(HEADINGS > 0, left, right)
    lengths[np.abs(HEADINGS) <= 10] = 0.1
    return lengths, (lengths < 1.0).astype(float)


def passes_on_the_side_last_turned(net: Network) -> bool:
    """After a left turn away from a rock, the next VMT with the rock still dead ahead and both sides
    equally open turns left again; a fresh vehicle (no turn yet) passes on the right."""
    fresh = Engine(net)
    _settle(fresh, *_ahead_blocked(1.0, 1.0))
    if HEADINGS[int(_group(fresh, "chosen_turn").argmax())] >= 0:
        return False
    e = Engine(net)
    _settle(e, *_ahead_blocked(1.0, 0.3))  # only the left open: it turns left
    if HEADINGS[int(_group(e, "chosen_turn").argmax())] <= 0:
        return False
    for m in (0.02, 0.04):  # ticks between VMTs leave the memory alone
        e.set_input("movement", m)
        e.settle()
    _settle(e, *_ahead_blocked(1.0, 1.0))
    return bool(HEADINGS[int(_group(e, "chosen_turn").argmax())] > 0)


def test_level1_passes_a_rock_on_the_side_it_last_turned_to_and_without_the_memory_it_does_not():
    """TURN SIDE, LAST SIDE, PASS LEFT / PASS RIGHT: a vehicle turning in place in front of a rock keeps
    turning the way it turned (to and fro, level 1 froze on seeds 70, 71 and 89 of the reported set)."""
    for net in (paper_level1(), paper(), paper_level3()):
        assert passes_on_the_side_last_turned(net)
        e = Engine(net)
        _settle(e, *_ahead_blocked(1.0, 0.3))
        assert e.output("turn_side") == 1.0 and e.output("last_side") == 0.0  # the side before this VMT
        _settle(e, *_ahead_blocked(1.0, 1.0))
        assert e.output("last_side") == 1.0
    no_memory = _mutant(paper_level1(), drop_links=lambda link: link["source"] == "turn_side")
    assert not passes_on_the_side_last_turned(no_memory)
    fixed_right = _mutant(paper_level1(), drop_links=lambda link: link["source"] == "pass_left")
    assert not passes_on_the_side_last_turned(fixed_right)


def test_the_one_back_link_of_the_memory_loop_is_the_memory():
    """CHOSEN TURN -> TURN SIDE -> LAST SIDE -> PASS ... -> TURN CHOICES -> CHOSEN TURN is a loop; the search
    for back links makes TURN SIDE -> LAST SIDE the back link, so tags flow on every other link as before."""
    from finegrain.engine import compile_network

    for net in (paper_level1(), paper(), paper_level3()):
        back = {(link.source, link.target) for link, b in zip(net.links, compile_network(net).back_link, strict=True)
                if b}
        assert {lk for lk in back if not lk[0].startswith(("stall", "escape"))} == {("turn_side", "last_side")}


# --- ESCAPE ---------------------------------------------------------------------------------------------


def _vmt_tick(e: Engine, progress: float, lengths, obstacles, goal_deg: float) -> None:
    e.set_input("progress", progress)
    _settle(e, lengths, obstacles, goal_deg)


def test_escape_latches_on_a_stall_with_hysteresis_and_releases():
    """STALL integrates NO PROGRESS once per VMT; ESCAPE engages at 0.7, holds while STALL drains,
    and releases; while it is engaged the goal's votes are cancelled."""
    e = Engine(paper_level3())
    lengths, obstacles = np.ones(K), np.zeros(K)
    stall, escape = [], []
    for _ in range(30):
        _vmt_tick(e, 0.0, lengths, obstacles, goal_deg=60.0)
        stall.append(e.output("stall"))
        escape.append(e.output("escape"))
        if escape[-1]:
            # ESCAPE cancels PURSUE GOAL: not toward +60 but the least turn on the side it last turned to
            # (left, toward the goal, before it engaged).
            assert HEADINGS[int(_group(e, "chosen_turn").argmax())] == 10
    on = escape.index(1.0)
    assert 6 <= on <= 10 and stall[on] >= 0.7 and all(s < 0.7 for s in stall[:on])
    off = escape.index(0.0, on)
    assert stall[off - 1] < 0.7 and off - on >= 5  # held well below the level that set it
    assert escape[off + 1:].count(1.0) > 0  # stalled still: it engages again
    # Progress resumes: STALL drains and ESCAPE stays off.
    for _ in range(20):
        _vmt_tick(e, 1.0, lengths, obstacles, goal_deg=60.0)
    assert e.output("escape") == 0.0 and e.output("stall") < 0.1
    assert HEADINGS[int(_group(e, "chosen_turn").argmax())] == 60


def test_escape_updates_once_per_vmt_whatever_the_ticks_between():
    """Its clock is the PROGRESS tag: MOVEMENT and GRADIENT FIELD between VMTs leave STALL alone."""
    e = Engine(paper_level3())
    _vmt_tick(e, 0.0, np.ones(K), np.zeros(K), 0.0)
    before = e.output("stall")
    for m in (0.05, 0.1, 0.15):
        e.set_input("movement", m)
        e.settle()
    assert e.output("stall") == before


def test_escape_commits_to_the_side_level_1_last_turned_to():
    """ESCAPE LEFT / RIGHT read level 1's LAST SIDE: with two equal ways open and the goal cancelled, ESCAPE
    takes the one on the side the vehicle turned to last; without ESCAPE LEFT (the old fixed commitment) it
    takes the right, against level 1's PASS LEFT."""
    def choice_after_left_turn(net: Network) -> float:
        e = Engine(net)
        lengths, obstacles = np.full(K, 0.1), np.ones(K)
        left, right = HEADINGS.tolist().index(50), HEADINGS.tolist().index(-50)
        only_left, obstacles_left = lengths.copy(), obstacles.copy()
        only_left[left], obstacles_left[left] = 1.0, 0.0
        both, obstacles_both = lengths.copy(), obstacles.copy()
        both[[left, right]], obstacles_both[[left, right]] = 1.0, 0.0
        for _ in range(12):  # stall until ESCAPE engages, turning left
            _vmt_tick(e, 0.0, only_left, obstacles_left, 0.0)
        assert e.output("escape") == 1.0 and e.output("last_side") == 1.0
        _vmt_tick(e, 0.0, both, obstacles_both, 0.0)
        return float(HEADINGS[int(_group(e, "chosen_turn").argmax())])

    assert choice_after_left_turn(paper_level3()) == 50
    fixed_right = _mutant(paper_level3(), drop_links=lambda link: link["source"] == "escape_left")  # the old ESCAPE
    assert choice_after_left_turn(fixed_right) == -50
