"""Versions: the same network is the same id; a diff names every object added, removed and changed."""

from __future__ import annotations

from pathlib import Path

from finegrain.model import load_network, network_to_data, validate_network
from finegrain.studies.versions import canonical_text, diff, version_id

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


def test_the_same_network_has_the_same_id_however_its_file_is_written():
    net = load_network(NETWORKS / "paper.json")
    again = validate_network(network_to_data(net))
    assert version_id(net) == version_id(again)
    assert len(version_id(net)) == 64 and canonical_text(net) == canonical_text(again)
    assert version_id(load_network(NETWORKS / "paper_level3.json")) != version_id(net)


def test_a_diff_names_what_was_added_removed_and_changed_with_the_fields():
    a = load_network(NETWORKS / "paper.json")
    data = network_to_data(a)
    data["links"][0]["weight"] = -0.25
    removed = data["links"].pop(1)
    data["units"].append({"id": "probe", "kind": "compute"})
    data["units"][5]["label"] = "renamed"
    data["name"] = "paper, edited"
    b = validate_network(data)
    d = diff(a, b)
    assert not d.empty and diff(a, a).empty
    first = f"{a.links[0].source} -> {a.links[0].target}"
    assert d.links.removed == (f"{removed['source']} -> {removed['target']}",)
    assert [(c.id, c.fields) for c in d.links.changed] == [(first, {"weight": (a.links[0].weight, -0.25)})]
    assert d.units.added == ("probe",)
    assert [c.id for c in d.units.changed] == [a.units[5].id] and "label" in d.units.changed[0].fields
    assert d.network == {"name": (a.name, "paper, edited")}
    assert not d.groups and not d.behaviors
    text = "\n".join(d.lines())
    assert f"~ link {first}: weight" in text and "+ unit probe" in text
    assert d.as_dict()["links"]["changed"][0]["fields"]["weight"] == [a.links[0].weight, -0.25]
