"""The network's scene nodes on a real viser server and a real runtime, as cheap for software WebGL as they are
drawn: circles with nothing to show out of view, links merged into a few plain meshes, clicks and drags on the
plain base discs mapped to the unit under the pointer; and the merged shapes themselves."""

from __future__ import annotations

import contextlib
import dataclasses
import io
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from finegrain.bench.clients import free_port
from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.ui.network_view import HIDDEN_M, RADIUS, SCALE
from finegrain.ui.scene import LiveView
from finegrain.ui.shapes import SIDES, arrows_mesh, discs_mesh, plain_color, segments_mesh


@pytest.fixture
def view():
    runtime = Runtime(load_network(default_network()), playing=False)  # no thread: frames drawn by the test
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield LiveView(server, runtime), runtime
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def test_only_circles_with_something_to_show_are_in_view_and_sized_by_magnitude(view):
    live, rt = view
    snap = rt.snapshot()
    n = len(snap.unit_ids)
    o = np.linspace(-1, 1, n)
    o[n // 2] = 0.004  # rounds to size 0: nothing to show
    live.draw(dataclasses.replace(snap, outputs=o))
    net = live.network
    disc_at, ring_at = net._disc.batched_positions[:n], net._ring.batched_positions[:n]
    shown_disc, shown_ring = disc_at[:, 2] != HIDDEN_M, ring_at[:, 2] != HIDDEN_M
    size = SCALE * RADIUS / 32 * np.round(32 * np.abs(o))
    assert np.array_equal(shown_disc, (o > 0) & (size > 0)) and np.array_equal(shown_ring, (o < 0) & (size > 0))
    assert np.allclose(disc_at[shown_disc, :2], net.positions[shown_disc])  # filled discs where positive
    assert np.allclose(ring_at[shown_ring, :2], net.positions[shown_ring])  # open rings where negative
    assert np.allclose(net._disc.batched_scales[:n][shown_disc], size[shown_disc])
    assert np.all(net._disc.batched_positions[n:, 2] == HIDDEN_M)  # spare instances too


def test_links_are_a_few_plain_meshes_with_two_triangles_a_link(view):
    live, rt = view
    snap = rt.snapshot()
    live.draw(snap)
    meshes = live.network._links
    assert 1 <= len(meshes) <= 12  # three kinds, four shades
    assert sum(len(h.faces) for h in meshes.values()) == 2 * len(snap.network.links)


def test_a_click_or_drag_on_the_base_discs_names_the_unit_under_the_pointer_for_the_whole_drag(view):
    live, rt = view
    live.draw(rt.snapshot())
    net = live.network
    k = rt.snapshot().unit_ids.index("speed")
    x, y = net.positions[k]
    assert net._unit_on_ray((x + 1.0, y - 0.5, 400.0), (0.0, 0.0, -1.0)) == k  # inside its circle
    assert net._unit_on_ray((x + SCALE * 0.5, y, 400.0), (0.0, 0.0, -1.0)) is None  # between circles
    drag = [SimpleNamespace(client_id=1, phase=p, start_position=(x, y, 0.05) if p == "start" else (x + 30, y, 0.05))
            for p in ("start", "update", "end")]
    assert [net._dragged(e, "move") for e in drag] == [k, k, k]  # the unit moved away from the start point
    assert net._drags == {}
    net._dragged(drag[0], "wire")
    net.forget(1)  # the browser left mid-drag
    assert net._drags == {}


def test_merged_shapes_hold_every_piece():
    centers = np.array([[0.0, 0.0], [10.0, 5.0]])
    v, f = discs_mesh(centers, np.array([1.0, 2.0]), 0.05)
    assert v.shape == (2 * (SIDES + 1), 3) and f.shape == (2 * SIDES, 3) and f.max() == len(v) - 1
    assert np.allclose(np.linalg.norm(v[SIDES + 2:, :2] - centers[1], axis=1), 2.0)  # the second disc's rim
    v, f = segments_mesh(np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]]), 0.6, 0.0)
    assert np.allclose(sorted(set(v[:, 1])), [-0.3, 0.3]) and f.shape == (2, 3)
    v, f = arrows_mesh(np.array([[5.0, 5.0, 0.0, 1.0]]), 2.5, 0.4, 0.02)
    assert f.shape == (3, 3) and np.isclose(v[:, 1].max(), 6.25)  # the tip, half the length ahead
    # Counter-clockwise seen from above (the camera looks down): every triangle faces up.
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0)


def test_plain_colors_show_as_the_batched_ones():
    assert plain_color((0, 0, 0)) == (0, 0, 0) and plain_color((255, 255, 255)) == (255, 255, 255)
    assert plain_color((70, 70, 70)) == (143, 143, 143)  # sRGB encoding of the linear 0.27
