"""The editing parts of the UI without a browser: typed weights, which link a click is near, the heading labels,
the new unit's proposed id, the episode's end, the keys' help."""

from __future__ import annotations

import json

import numpy as np
import pytest

from finegrain.model import load_network, network_to_data, parse_network
from finegrain.resources import default_network
from finegrain.ui.editor import next_free_id
from finegrain.ui.keys import KEYS, help_table
from finegrain.ui.layout import layout
from finegrain.ui.network_view import capacity, heading_labels
from finegrain.ui.text import numbers, plain
from finegrain.ui.wiring import nearest_link, nearest_unit, parse_weight


@pytest.mark.parametrize("text, value", [("-0.6", -0.6), ("-.6", -0.6), (" +1 ", 1.0), ("0", 0.0),
                                         ("\u22120.25", -0.25), ("-1", -1.0), ("5e-1", 0.5)])
def test_a_typed_weight_keeps_its_sign(text, value):
    assert parse_weight(text) == value


@pytest.mark.parametrize("text", ["-", "", "abc", "1.5", "-2", "nan", "inf"])
def test_a_typed_weight_that_is_not_one_says_so(text):
    with pytest.raises(ValueError, match="weight"):
        parse_weight(text)


def test_a_click_on_a_links_line_finds_that_link_and_one_on_a_unit_finds_the_unit():
    net = load_network(default_network())
    world = layout(net)
    index = net.unit_index()
    for k in (0, len(net.links) // 2, len(net.links) - 1):
        lk = net.links[k]
        a, b = world[index[lk.source]], world[index[lk.target]]
        mid = (a + b) / 2
        found = nearest_link(net, world, mid)
        assert found is not None
        f = net.links[found]
        fa, fb = world[index[f.source]], world[index[f.target]]
        d = fb - fa
        t = np.clip(np.dot(mid - fa, d) / np.dot(d, d), 0, 1)
        assert np.linalg.norm(fa + t * d - mid) < 1e-6  # a link through that very point
    assert nearest_unit(world, world[index["speed"]] + 1.0) == index["speed"]
    assert nearest_link(net, world, (-500.0, -500.0)) is None


def test_heading_labels_put_left_turns_on_the_left():
    net = load_network(default_network())
    labels = heading_labels(net, layout(net))
    degrees = [(x, text) for x, _, text in labels if text.endswith("°")]
    assert degrees[0][1] == "-70°" and degrees[-1][1] == "+70°"  # index order: -70 first, +70 last
    xs = {text: x for x, text in degrees}
    assert xs["+70°"] < xs["0°" if "0°" in xs else "+10°"] < xs["-70°"]  # +70 (a left turn) is leftmost
    assert labels[-1][2].startswith("◀ left turns")


def test_a_network_without_headings_gets_no_heading_labels():
    data = network_to_data(load_network(default_network()))
    data["meta"] = {}
    net = parse_network(json.dumps(data))
    assert heading_labels(net, layout(net)) == []


def test_the_proposed_unit_id_is_free_and_the_shown_numbers_are_plain():
    net = load_network(default_network())
    assert next_free_id(net, "speed") == "speed.0" and next_free_id(net, "fresh") == "fresh"
    assert next_free_id(net, "length") == "length"  # a group's name is free as a unit id
    assert next_free_id(net, "length.3") == "length.3.0"
    assert numbers([np.float64(5.35), np.float64(1.0)]) == "[5.35, 1]"
    assert plain("cul_de_sac") == "cul\\_de\\_sac"


def test_the_unit_meshes_have_room_to_grow():
    assert capacity(0) == 0 and capacity(1) == 64 and capacity(168) == 256 and capacity(256) >= 320


def test_every_key_is_in_the_help():
    table = help_table()
    for key in KEYS:
        assert key.shown() in table
    assert "Ctrl+Z" in table and "Ctrl+Shift+Z or Ctrl+Y" in table and "Space" in table and "Esc" in table


def test_the_episode_end_says_how_it_ended():
    import dataclasses

    from finegrain.runtime import Runtime
    from finegrain.ui.episode import ending

    snap = Runtime(load_network(default_network()), playing=False).snapshot()
    assert ending(snap) is None
    goal = dataclasses.replace(snap, time_s=36.5, metrics={**snap.metrics, "end": "goal", "collisions": 0})
    assert ending(goal).startswith("**Episode over: reached the goal at 36.5 s, no collision.**")
    stuck = dataclasses.replace(snap, time_s=80.0, metrics={**snap.metrics, "end": "stuck", "collisions": 2})
    assert "stuck at 80.0 s" in ending(stuck) and "after 2 collisions" in ending(stuck)
