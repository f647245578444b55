"""Where the field, the network and the camera sit in the one viser scene."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from finegrain.model import load_network, network_to_data, parse_network
from finegrain.resources import default_network, networks_dir
from finegrain.ui.camera import REF_ASPECT, REF_PX, content_bounds, fitted_view, top_view
from finegrain.ui.layout import FIELD_M, GAP_M, HALF_ROW, LABEL_CHAR_PX, ORIGIN, SCALE, group_labels, layout, to_layout
from finegrain.ui.network_view import RADIUS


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


LABEL_PX_HIGH = 10.0  # a label's glyphs at the UI's scale (5.8 px a character wide), measured on screenshots


def _label_boxes(labels, view, w, h):
    """Each label's box in pixels on a w x h canvas, from its anchor (text LABEL_CHAR_PX a character)."""
    boxes = []
    for _, text, x, y, anchor in labels:
        px, py = view.project((x, y), w, h)
        tw = len(text) * LABEL_CHAR_PX
        left = {"center-left": px, "center-right": px - tw}.get(anchor, px - tw / 2)
        top = {"bottom-center": py - LABEL_PX_HIGH, "top-center": py}.get(anchor, py - LABEL_PX_HIGH / 2)
        boxes.append((text, left, top, left + tw, top + LABEL_PX_HIGH))
    return boxes


@pytest.mark.parametrize(("name", "into_field_px"), [("paper.json", 0), ("paper_level1.json", 0),
                                                     ("paper_level3.json", 16)])
def test_group_labels_at_the_first_view_cover_no_circle_no_other_label_and_stay_on_the_canvas(name, into_field_px):
    """At the reference canvas (a 1280x720 window between its panels), every group label is whole on the canvas,
    clear of every unit's circle and of every other label, and off the field (the three levels' wider view lets
    the longest row label reach 15 px into it; 25 px before these labels were placed). A label placement that
    puts the memory units' labels left of them (into the links and their neighbours' labels) fails this."""
    net = load_network(networks_dir() / name)
    units = layout(net)
    labels = group_labels(net, units)
    view = fitted_view((FIELD_M, FIELD_M), net)  # the view the UI opens with
    w, h = REF_PX, REF_PX / REF_ASPECT
    boxes = _label_boxes(labels, view, w, h)
    field_right = view.project((FIELD_M, 0.0), w, h)[0]
    r = SCALE * RADIUS * h / 2 / view.half_height_m()  # a full circle's radius in pixels
    centres = [view.project(xy, w, h) for xy in units]
    for text, x0, y0, x1, y1 in boxes:
        assert 0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h, (text, x0, x1)
        assert x0 >= field_right - into_field_px, (text, x0, field_right)
        for cx, cy in centres:  # the nearest point of the box to the centre is farther than the radius
            assert math.dist((cx, cy), (min(max(cx, x0), x1), min(max(cy, y0), y1))) > r * 0.8, (text, cx, cy)
    for (a, *ba), (b, *bb) in itertools.combinations(boxes, 2):
        apart = ba[2] <= bb[0] or bb[2] <= ba[0] or ba[3] <= bb[1] or bb[3] <= ba[1]
        assert apart, (a, b)
