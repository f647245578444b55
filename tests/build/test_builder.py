"""The building API: place-coded groups and the common link patterns."""

from __future__ import annotations

import pytest

from finegrain.build import NetworkBuilder, random_network
from finegrain.engine import Engine
from finegrain.model import NetworkError


def test_place_coded_groups_and_link_patterns():
    b = NetworkBuilder(name="patterns", meta={"headings_deg": [-10, 0, 10]})
    b.behavior("trajectory_selection", 1, label="TRAJECTORY SELECTION")
    length = b.place_coded("length", 3, kind="input", tag="length")
    safe = b.place_coded("safe_trajectory", 3, behavior="trajectory_selection", output={"fn": "relu"})
    left = b.place_coded("unsafe_left_neighbor", 3, behavior="trajectory_selection")
    right = b.place_coded("unsafe_right_neighbor", 3, behavior="trajectory_selection")
    value = b.single("chosen_value")
    b.one_to_one(length, safe, 0.8)
    b.from_neighbor(safe, left, "left", -0.5)
    b.from_neighbor(safe, right, "right", -0.5)
    b.all_to_one(safe, value, 0.3)
    net = b.build()

    assert length == ["length.0", "length.1", "length.2"]
    assert [u.id for u in net.group_units("safe_trajectory")] == safe
    links = {(link.source, link.target): link.weight for link in net.links}
    assert links[("length.1", "safe_trajectory.1")] == 0.8
    # Headings increase with the index and positive is left: k's left neighbor is k + 1.
    assert ("safe_trajectory.1", "unsafe_left_neighbor.0") in links
    assert ("safe_trajectory.2", "unsafe_left_neighbor.1") in links
    assert not any(t == "unsafe_left_neighbor.2" for _, t in links)
    assert ("safe_trajectory.0", "unsafe_right_neighbor.1") in links
    assert not any(t == "unsafe_right_neighbor.0" for _, t in links)
    assert sum(1 for _, t in links if t == "chosen_value") == 3
    assert net.meta == {"headings_deg": [-10, 0, 10]}
    assert net.groups[1].behavior == "trajectory_selection"

    e = Engine(net)
    e.set_inputs({"length.0": 1.0, "length.1": 0.5, "length.2": 0.0})
    e.settle()
    assert e.output("chosen_value") == pytest.approx(0.3 * 0.8 * 1.5)


def test_builder_validates_on_build():
    b = NetworkBuilder()
    b.input("a")
    b.unit("c", update_on=["nobody"])
    b.link("a", "c", 2.0)
    with pytest.raises(NetworkError) as info:
        b.build()
    # Types and shapes are checked first; the rules between objects once those hold.
    assert [line.split(":")[0] for line in info.value.lines()] == ["links[0].weight"]
    b.links[0]["weight"] = 1.0
    with pytest.raises(NetworkError) as info:
        b.build()
    assert info.value.lines() == ["units[1].update_on[0]: tag 'nobody' is emitted by no input unit"]


def test_one_to_one_needs_equal_sizes():
    b = NetworkBuilder()
    with pytest.raises(ValueError, match="one size"):
        b.one_to_one(["a", "b"], ["c"], 1.0)


def test_random_networks_are_seeded_and_sized():
    a = random_network(500, 3000, seed=1)
    b = random_network(500, 3000, seed=1)
    c = random_network(500, 3000, seed=2)
    assert a == b and a != c
    assert len(a.links) == 3000 and len(a.units) >= 500
    kinds = {u.activation for u in a.units if not u.is_input}
    assert kinds >= {"sum", "product", "max", "min", "wta"}
    assert any(not beh.enabled for beh in a.behaviors)
    assert any(u.update_on for u in a.units)
