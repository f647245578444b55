"""The study spec: strict like the network format, every wrong field named; TOML and JSON files alike."""

from __future__ import annotations

import pytest

from finegrain.studies.spec import SpecError, load_spec, parse_seeds, validate_spec

GOOD = {"name": "fusion vs priority", "networks": ["networks/paper.json"], "arbitrations": ["fusion", "priority"],
        "seeds": "0-39", "settings": {"max_time": 120.0}}


def test_seeds_read_as_ranges_and_lists():
    assert parse_seeds("0-3,7,9-10") == [0, 1, 2, 3, 7, 9, 10]
    assert validate_spec({**GOOD, "seeds": [5, 1]}).seed_list() == [5, 1]
    assert validate_spec(GOOD).episode_settings().max_time == 120.0


@pytest.mark.parametrize("change, message", [
    ({"colour": "red"}, "colour: Extra inputs are not permitted"),
    ({"seeds": "9-3"}, "seeds: '9-3': an empty range"),
    ({"seeds": "a-b"}, "seeds: 'a-b' is not a list of seeds"),
    ({"seeds": []}, "seeds: no seed given"),
    ({"networks": []}, "networks: List should have at least 1 item"),
    ({"arbitrations": ["vote"]}, "arbitrations[0]: Input should be 'fusion' or 'priority'"),
    ({"difficulties": ["brutal"]}, "difficulties: unknown difficulty 'brutal'"),
    ({"settings": {"max_tme": 1.0}}, "settings: unknown setting 'max_tme'"),
    ({"settings": {"max_time": "60"}}, "settings: max_time: Input should be a valid number"),
    ({"settings": {"scenario": "gap"}}, "settings: 'scenario' is a dimension of the study"),
    ({"faults": [{"dropout": 2.0}]}, "faults[0].dropout: Input should be less than or equal to 1"),
])
def test_each_wrong_field_is_named(change, message):
    with pytest.raises(SpecError) as err:
        validate_spec({**GOOD, **change})
    assert message in str(err.value)


def test_a_toml_and_a_json_spec_read_the_same(tmp_path):
    (tmp_path / "s.toml").write_text('name = "fusion vs priority"\nnetworks = ["networks/paper.json"]\n'
                                     'arbitrations = ["fusion", "priority"]\nseeds = "0-39"\n'
                                     '[settings]\nmax_time = 120.0\n')
    import json

    (tmp_path / "s.json").write_text(json.dumps(GOOD))
    assert load_spec(tmp_path / "s.toml") == load_spec(tmp_path / "s.json") == validate_spec(GOOD)
    (tmp_path / "bad.json").write_text('{"name": "x", "seeds": NaN}')
    with pytest.raises(SpecError, match=r"bad\.json: not valid JSON: NaN is not a number"):
        load_spec(tmp_path / "bad.json")
    with pytest.raises(SpecError, match=r"missing\.toml: cannot read"):
        load_spec(tmp_path / "missing.toml")
