"""Format v1: strict parsing, every validation rule with the path of what breaks it, and valid variants."""

from __future__ import annotations

import copy

import pytest

from finegrain.model import NetworkError, validate_network

SPEC_EXAMPLE = {
    "format": "finegrain.network",
    "version": 1,
    "name": "paper-level1",
    "description": "free text",
    "behaviors": [{"id": "trajectory_selection", "label": "TRAJECTORY SELECTION", "level": 1, "enabled": True}],
    "groups": [
        {"id": "length", "label": "LENGTH"},
        {"id": "obstacle", "label": "OBSTACLE"},
        {"id": "safe_trajectory", "label": "SAFE TRAJECTORY", "behavior": "trajectory_selection"},
        {"id": "turn_choices", "label": "TURN CHOICES"},
    ],
    "units": [
        {"id": "length.0", "group": "length", "kind": "input", "tag": "length"},
        {"id": "obstacle.0", "group": "obstacle", "kind": "input"},
        {"id": "safe_trajectory.0", "group": "safe_trajectory", "kind": "compute", "activation": "sum",
         "output": {"fn": "relu"}, "position": [0.0, 2.0]},
        {"id": "turn_choices.0", "group": "turn_choices", "kind": "compute", "activation": "sum",
         "output": {"fn": "identity"}, "update_on": ["length", "obstacle"], "position": [0.0, 4.0], "label": "-70 deg"},
    ],
    "links": [
        {"source": "length.0", "target": "safe_trajectory.0", "weight": 0.8},
        {"source": "obstacle.0", "target": "safe_trajectory.0", "weight": -0.6},
        {"source": "safe_trajectory.0", "target": "turn_choices.0", "weight": 1.0},
    ],
}


def mutate(fn):
    data = copy.deepcopy(SPEC_EXAMPLE)
    fn(data)
    return data


def setp(path, value):
    def apply(d):
        *head, last = path
        for p in head:
            d = d[p]
        d[last] = value
    return apply


def delp(path):
    def apply(d):
        *head, last = path
        for p in head:
            d = d[p]
        del d[last]
    return apply


def add_unit(u):
    return lambda d: d["units"].append(u)


def add_link(link):
    return lambda d: d["links"].append(link)


# (what breaks, mutation, path and words the error must contain)
RULES = [
    ("missing format", delp(["format"]), "format: required field is missing"),
    ("other format", setp(["format"], "other"), "format:"),
    ("future version", setp(["version"], 2), "version: version 2 is newer"),
    ("version zero", setp(["version"], 0), "version: unknown format version 0"),
    ("version as bool", setp(["version"], True), "version: expected the integer 1"),
    ("version as string", setp(["version"], "1"), "version: expected the integer 1"),
    ("missing units", delp(["units"]), "units: required field is missing"),
    ("missing links", delp(["links"]), "links: required field is missing"),
    ("unknown top field", setp(["colour"], 1), "colour: unknown field"),
    ("unknown unit field", setp(["units", 2, "colour"], 1), "units[2].colour: unknown field"),
    ("empty name", setp(["name"], ""), "name:"),
    ("name not a string", setp(["name"], 5), "name:"),
    ("bad unit id", setp(["units", 2, "id"], "safe trajectory"), "units[2].id:"),
    ("long unit id", setp(["units", 2, "id"], "x" * 129), "units[2].id:"),
    ("duplicate unit id", setp(["units", 3, "id"], "safe_trajectory.0"), "units[3].id: 'safe_trajectory.0' is already"),
    ("unknown kind", setp(["units", 2, "kind"], "hidden"), "units[2].kind:"),
    ("unknown activation", setp(["units", 2, "activation"], "mean"), "units[2].activation:"),
    ("unknown output fn", setp(["units", 2, "output"], {"fn": "sigmoid"}), "units[2].output:"),
    ("unknown output parameter", setp(["units", 2, "output"], {"fn": "linear", "gian": 2}),
        "units[2].output.gian: unknown field"),
    ("relu with a parameter", setp(["units", 2, "output"], {"fn": "relu", "gain": 2}),
        "units[2].output.gain: unknown field"),
    ("parameter as string", setp(["units", 2, "output"], {"fn": "tanh", "gain": "2"}),
        "units[2].output.gain: expected a finite number (got '2')"),
    ("parameter NaN", setp(["units", 2, "output"], {"fn": "tanh", "gain": float("nan")}),
        "units[2].output.gain: expected a finite number"),
    ("parameter infinite", setp(["units", 2, "output"], {"fn": "linear", "bias": float("inf")}),
        "units[2].output.bias: expected a finite number"),
    ("parameter bool", setp(["units", 2, "output"], {"fn": "threshold", "theta": True}),
        "units[2].output.theta: expected a finite number"),
    ("piecewise one point", setp(["units", 2, "output"], {"fn": "piecewise", "points": [[0, 0]]}),
        "units[2].output.points:"),
    ("piecewise x not increasing", setp(["units", 2, "output"], {"fn": "piecewise", "points": [[0, 0], [0, 1]]}),
        "units[2].output.points[1][0]: x = 0 does not increase"),
    ("piecewise x outside", setp(["units", 2, "output"], {"fn": "piecewise", "points": [[-2, 0], [0, 1]]}),
        "units[2].output.points[0][0]: x = -2 is outside"),
    ("piecewise point of three", setp(["units", 2, "output"], {"fn": "piecewise", "points": [[0, 0, 1], [0.5, 1]]}),
        "units[2].output.points[0]:"),
    ("piecewise y NaN", setp(["units", 2, "output"], {"fn": "piecewise", "points": [[0, float("nan")], [0.5, 1]]}),
        "units[2].output.points[0][1]: expected a finite number"),
    ("empty update_on", setp(["units", 3, "update_on"], []), "units[3].update_on:"),
    ("repeated update_on", setp(["units", 3, "update_on"], ["length", "length"]),
        "units[3].update_on[1]: tag 'length' is repeated"),
    ("update_on tag nobody emits", setp(["units", 3, "update_on"], ["lenght"]),
        "units[3].update_on[0]: tag 'lenght' is emitted by no input unit"),
    ("input with activation", setp(["units", 0, "activation"], "sum"),
        "units[0].activation: an input unit has no activation"),
    ("input with output", setp(["units", 0, "output"], {"fn": "relu"}), "units[0].output: an input unit has no output"),
    ("input with update_on", setp(["units", 0, "update_on"], ["length"]),
        "units[0].update_on: an input unit has no update_on"),
    ("compute with tag", setp(["units", 2, "tag"], "x"), "units[2].tag: a compute unit emits no tag"),
    ("position of one", setp(["units", 2, "position"], [1.0]), "units[2].position:"),
    ("position of three", setp(["units", 2, "position"], [1.0, 2.0, 3.0]), "units[2].position:"),
    ("position infinite", setp(["units", 2, "position"], [1.0, float("inf")]),
        "units[2].position[1]: expected a finite number"),
    ("unit in missing group", setp(["units", 2, "group"], "nowhere"), "units[2].group: no group has the id 'nowhere'"),
    ("group in missing behavior", setp(["groups", 0, "behavior"], "nobody"),
        "groups[0].behavior: no behavior has the id 'nobody'"),
    ("duplicate group", setp(["groups", 1, "id"], "length"), "groups[1].id: 'length' is already"),
    ("duplicate behavior", lambda d: d["behaviors"].append({"id": "trajectory_selection", "level": 2}),
        "behaviors[1].id: 'trajectory_selection' is already"),
    ("level below one", setp(["behaviors", 0, "level"], 0), "behaviors[0].level:"),
    ("level as float", setp(["behaviors", 0, "level"], 1.5), "behaviors[0].level:"),
    ("missing level", delp(["behaviors", 0, "level"]), "behaviors[0].level: required field is missing"),
    ("enabled as int", setp(["behaviors", 0, "enabled"], 1), "behaviors[0].enabled:"),
    ("link from missing unit", setp(["links", 0, "source"], "ghost"), "links[0].source: no unit has the id 'ghost'"),
    ("link to missing unit", setp(["links", 0, "target"], "ghost"), "links[0].target: no unit has the id 'ghost'"),
    ("link to an input", add_link({"source": "safe_trajectory.0", "target": "length.0", "weight": 0.5}),
        "links[3].target: 'length.0' is an input unit"),
    ("duplicate link", add_link({"source": "length.0", "target": "safe_trajectory.0", "weight": 0.1}),
        "links[3]: links[0] already links"),
    ("weight above one", setp(["links", 0, "weight"], 1.5), "links[0].weight:"),
    ("weight as string", setp(["links", 0, "weight"], "0.5"), "links[0].weight: expected a finite number (got '0.5')"),
    ("weight NaN", setp(["links", 0, "weight"], float("nan")), "links[0].weight: expected a finite number"),
    ("weight bool", setp(["links", 0, "weight"], True), "links[0].weight: expected a finite number"),
    ("missing weight", delp(["links", 0, "weight"]), "links[0].weight: required field is missing"),
    ("meta not an object", setp(["meta"], [1]), "meta:"),
    ("wta outside a group", add_unit({"id": "w", "activation": "wta"}),
        "units[4].activation: a 'wta' unit must belong to a group"),
    ("wta gates differ", lambda d: d["units"].extend([
        {"id": "w0", "group": "turn_choices", "activation": "wta", "update_on": ["length"]},
        {"id": "w1", "group": "turn_choices", "activation": "wta"}]),
        "units[5].update_on: 'wta' units of group 'turn_choices' must share update_on"),
    ("units not a list", setp(["units"], {}), "units:"),
]


@pytest.mark.parametrize("what, change, expected", RULES, ids=[r[0] for r in RULES])
def test_every_rule_is_enforced_with_its_path(what, change, expected):
    with pytest.raises(NetworkError) as info:
        validate_network(mutate(change))
    assert any(expected in line for line in info.value.lines()), info.value.lines()


def test_valid_variants_pass():
    ok = [
        lambda d: None,
        lambda d: d.update(units=[], links=[]),  # an empty network is valid
        add_unit({"id": "a.b:c-d[0]_E"}),
        lambda d: d["links"][2].update(source="safe_trajectory.0", target="safe_trajectory.0"),  # self link
        lambda d: d["units"].extend([  # wta gates equal as sets
            {"id": "w0", "group": "turn_choices", "activation": "wta", "update_on": ["length", "obstacle"]},
            {"id": "w1", "group": "turn_choices", "activation": "wta", "update_on": ["obstacle", "length"]}]),
        setp(["description"], ""),
        setp(["meta"], {"anything": [1, {"x": None}]}),
        setp(["links", 0, "weight"], -1),
    ]
    for change in ok:
        validate_network(mutate(change))
