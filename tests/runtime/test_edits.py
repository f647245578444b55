"""Edits as typed data: each edit's effect on the paper network, its one-line description, batches."""

from __future__ import annotations

from pathlib import Path

import pytest

from finegrain.model import NetworkError, load_network, network_to_data
from finegrain.runtime.edits import (
    EDIT_ADAPTER,
    AddBehavior,
    AddGroup,
    AddLink,
    AddUnit,
    DeleteBehavior,
    DeleteGroup,
    DeleteLink,
    DeleteUnit,
    EditBatch,
    EditError,
    PatchBehavior,
    PatchGroup,
    PatchLink,
    PatchUnit,
    ReplaceNetwork,
    SetEnabled,
    apply_edits,
    describe,
)

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


@pytest.fixture(scope="module")
def paper():
    return load_network(NETWORKS / "paper.json")


def _link(net, source, target):
    return next((link for link in net.links if (link.source, link.target) == (source, target)), None)


def test_the_issue_example_parses_as_a_patch_link():
    edit = EDIT_ADAPTER.validate_python({"op": "patch_link", "source": "a", "target": "b", "weight": -0.5})
    assert isinstance(edit, PatchLink) and edit.weight == -0.5
    assert edit.describe() == "set link a -> b to -0.5"


def test_descriptions_say_what_an_edit_does():
    assert AddLink(link={"source": "safe_path.7", "target": "turn_choices.7", "weight": -0.5}).describe() == \
        "add link safe_path.7 -> turn_choices.7 (-0.5)"
    assert PatchUnit(unit="speed", output={"fn": "linear", "gain": 1.5}).describe() == \
        "change unit speed: output linear(gain 1.5)"
    assert PatchUnit(unit="speed", label=None).describe() == "change unit speed: no label"
    assert SetEnabled(behavior="pursue_goal", enabled=False).describe() == "disable behavior pursue_goal"
    batch = [AddUnit(unit={"id": f"u{k}"}) for k in range(5)]
    assert describe(batch) == "add compute unit u0; add compute unit u1; add compute unit u2; and 2 more"


def test_every_edit_changes_what_it_names(paper):
    s, t = paper.links[0].source, paper.links[0].target
    steps = [
        (AddUnit(unit={"id": "extra", "activation": "max"}), lambda n: n.units[-1].id == "extra"),
        (PatchUnit(unit="extra", output={"fn": "tanh", "gain": 2}), lambda n: n.units[-1].output.fn == "tanh"),
        (AddLink(link={"source": "speed", "target": "extra", "weight": 0.5}), lambda n: _link(n, "speed", "extra")),
        (PatchLink(source=s, target=t, weight=-0.25), lambda n: _link(n, s, t).weight == -0.25),
        (PatchUnit(unit="extra", id="renamed"), lambda n: _link(n, "speed", "renamed") is not None),
        (DeleteLink(source="speed", target="renamed"), lambda n: _link(n, "speed", "renamed") is None),
        (AddGroup(group={"id": "scratch"}), lambda n: n.groups[-1].id == "scratch"),
        (PatchGroup(group="scratch", label="SCRATCH"), lambda n: n.groups[-1].label == "SCRATCH"),
        (DeleteGroup(id="scratch"), lambda n: "scratch" not in {g.id for g in n.groups}),
        (SetEnabled(behavior="pursue_goal", enabled=False),
         lambda n: not next(b for b in n.behaviors if b.id == "pursue_goal").enabled),
        (PatchBehavior(behavior="pursue_goal", label="GOAL"),
         lambda n: next(b for b in n.behaviors if b.id == "pursue_goal").label == "GOAL"),
        (DeleteUnit(id="renamed"), lambda n: "renamed" not in n.unit_index()),
    ]
    net = paper
    for edit, holds in steps:
        net, data = apply_edits(net, [edit])
        assert holds(net), edit.describe()
        assert network_to_data(net) == data  # what the undo log diffs is exactly the new network


def test_a_unit_is_deleted_with_its_links(paper):
    n_links = sum("speed" in (link.source, link.target) for link in paper.links)
    net, _ = apply_edits(paper, [DeleteUnit(id="speed")])
    assert len(net.links) == len(paper.links) - n_links > 0


def test_pursue_goal_from_its_template_on_level_1_is_the_paper_network(paper):
    level1 = load_network(NETWORKS / "paper_level1.json")
    net, _ = apply_edits(level1, [AddBehavior(template="pursue_goal")])
    for key in ("behaviors", "groups", "units", "links"):
        assert network_to_data(net)[key] == network_to_data(paper)[key]
    with pytest.raises(NetworkError, match="already"):
        apply_edits(paper, [AddBehavior(template="pursue_goal")])


def test_escape_from_its_template_on_the_paper_network_is_paper_level3(paper):
    net, _ = apply_edits(paper, [AddBehavior(template="escape")])
    level3 = load_network(NETWORKS / "paper_level3.json")
    for key in ("behaviors", "groups", "units", "links"):
        assert network_to_data(net)[key] == network_to_data(level3)[key]
    with pytest.raises(NetworkError):  # ESCAPE reads FOLLOW GRADIENT: level 2 must be there
        apply_edits(load_network(NETWORKS / "paper_level1.json"), [AddBehavior(template="escape")])


def test_add_behavior_takes_a_template_or_a_fragment_not_both(paper):
    frag = {"behaviors": [{"id": "b9", "level": 3}], "groups": [{"id": "g9", "behavior": "b9"}],
            "units": [{"id": "g9.0", "group": "g9"}], "links": [{"source": "speed", "target": "g9.0", "weight": 1}]}
    net, _ = apply_edits(paper, [AddBehavior.model_validate({"fragment": frag})])
    assert net.units[-1].id == "g9.0"
    for bad in ({}, {"template": "pursue_goal", "fragment": frag}, {"fragment": frag, "params": {"k": 3}}):
        with pytest.raises(NetworkError):
            apply_edits(paper, [AddBehavior.model_validate(bad)])
    net, _ = apply_edits(net, [DeleteUnit(id="g9.0"), DeleteGroup(id="g9"), DeleteBehavior(id="b9")])
    assert network_to_data(net) == network_to_data(paper)


def test_a_batch_is_all_or_none_and_names_the_edit_at_fault(paper):
    good = PatchLink(source=paper.links[0].source, target=paper.links[0].target, weight=0.1)
    with pytest.raises(EditError) as missing:
        apply_edits(paper, [good, DeleteUnit(id="nope"), good])
    assert missing.value.path == "edits[1]"
    into_input = AddLink(link={"source": "speed", "target": "length.0", "weight": 1})
    with pytest.raises(NetworkError) as invalid:
        apply_edits(paper, [good, into_input, good])
    assert invalid.value.problems[0].path.startswith("edits[1]: links[")
    # Steps that are only valid together are fine in one batch: a link to a unit added after it.
    net, _ = apply_edits(paper, [AddLink(link={"source": "speed", "target": "late", "weight": 1}),
                                 AddUnit(unit={"id": "late"})])
    assert _link(net, "speed", "late") is not None


def test_bad_fields_are_refused_by_the_models_with_their_paths():
    with pytest.raises(ValueError) as err:
        EditBatch.model_validate({"edits": [{"op": "delete_unit", "id": "a"},
                                            {"op": "patch_link", "source": "a", "target": "b", "weight": 2},
                                            {"op": "patch_unit", "unit": "a", "gain": "1"}]})
    locs = {tuple(e["loc"]) for e in err.value.errors()}
    assert ("edits", 1, "patch_link", "weight") in locs and ("edits", 2, "patch_unit", "gain") in locs
    for bad in ({"op": "patch_link", "source": "a", "target": "b", "weight": float("nan")},
                {"op": "patch_link", "source": "a", "target": "b", "weight": "0.5"},
                {"op": "rename_everything"}):
        with pytest.raises(ValueError):
            EDIT_ADAPTER.validate_python(bad)


def test_replace_network_upgrades_and_validates(paper):
    level1 = load_network(NETWORKS / "paper_level1.json")
    net, _ = apply_edits(paper, [ReplaceNetwork(network=level1)])
    assert network_to_data(net) == network_to_data(level1)
    with pytest.raises(ValueError, match="newer"):
        ReplaceNetwork.model_validate({"network": {**network_to_data(level1), "version": 2}})
