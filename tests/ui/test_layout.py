"""Where the field, the network and the camera sit in the one viser scene."""

from __future__ import annotations

import json

import numpy as np

from app.model import load_network, network_to_data, parse_network
from app.resources import default_network
from app.ui.camera import REF_ASPECT, content_bounds, top_view
from app.ui.layout import FIELD_M, GAP_M, HALF_ROW, ORIGIN, SCALE, layout, to_layout


def test_the_network_sits_right_of_the_field_and_the_camera_frames_both():
    paper = layout(load_network(default_network()))
    assert paper[:, 0].min() == FIELD_M + GAP_M  # the first column: GAP_M right of the field (the labels' room)
    bounds = content_bounds((FIELD_M, FIELD_M), paper)
    for aspect in (REF_ASPECT, 0.6, 1.2, 2.0):  # the canvas of 1280x720 and of taller and wider windows
        view = top_view(bounds, aspect)
        assert view.position[:2] == view.look_at[:2] and view.up_direction == (0.0, 1.0, 0.0)
        w, h = 1000 * aspect, 1000
        for x, y in [(0, 0), (FIELD_M, FIELD_M), *paper]:  # the field's corners and every unit on the canvas
            px, py = view.project((x, y), w, h)
            assert 0 <= px <= w and 0 <= py <= h, (aspect, x, y)
    # Every canvas at least as wide as the reference gets the very same view (Reset View returns to it).
    assert top_view(bounds, 1.5) == top_view(bounds, REF_ASPECT) != top_view(bounds, 0.6)


def test_a_units_position_and_its_place_in_the_scene_are_one_map():
    net = load_network(default_network())
    world = layout(net)
    for u, xy in zip(net.units, world, strict=True):
        assert u.position is not None and to_layout(xy) == list(u.position)
    assert to_layout(ORIGIN) == [0.0, 0.0]


def test_units_without_a_position_get_a_row_per_group_above_the_others():
    data = network_to_data(load_network(default_network()))
    placed = max(u["position"][1] for u in data["units"])
    for u in data["units"]:
        if u.get("group") in ("turn_choices", "chosen_turn"):
            del u["position"]
    net = parse_network(json.dumps(data))
    world = layout(net)
    rows = {}
    for u, (x, y) in zip(net.units, world, strict=True):
        if u.group in ("turn_choices", "chosen_turn"):
            rows.setdefault(u.group, []).append((x, y))
    heights = set()
    for group in rows:
        xs, ys = np.array(rows[group]).T
        assert xs[0] == ORIGIN[0] - SCALE * HALF_ROW and np.all(np.diff(xs) == SCALE)  # in order from the left
        assert np.all(ys == ys[0]) and ys[0] > ORIGIN[1] + SCALE * placed  # one row, above the placed units
        heights.add(ys[0])
    assert len(heights) == len(rows) == 2  # a row per group
