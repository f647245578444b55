"""Format v1 as data: round trips (the spec example, ints and meta kept, random networks) and the JSON Schema."""

from __future__ import annotations

import json
import subprocess
import sys

from hypothesis import given, settings

from finegrain.model import dump_json_schema, dump_network, network_to_data, parse_network, validate_network
from finegrain.resources import static_dir

from ..strategies import examples, networks
from .test_rules import SPEC_EXAMPLE, mutate


def test_round_trip_of_the_spec_example():
    net = validate_network(SPEC_EXAMPLE)
    assert network_to_data(net) == SPEC_EXAMPLE
    assert json.loads(dump_network(parse_network(dump_network(net)))) == SPEC_EXAMPLE


def test_round_trip_keeps_ints_and_meta():
    data = mutate(lambda d: (d.update(meta={"headings_deg": [-70, 0, 70], "nested": {"k": [1, 2.5]}}),
                             d["links"][2].update(weight=1), d["units"][2].update(meta={"color": "#fff"})))
    text = dump_network(validate_network(data))
    assert '"weight": 1\n' in text or '"weight": 1,' in text
    assert json.loads(text) == data


@settings(max_examples=examples(200), deadline=None)
@given(networks())
def test_round_trip_of_random_networks(data):
    net = validate_network(data)
    assert network_to_data(net) == data
    assert network_to_data(parse_network(dump_network(net))) == data


def test_static_json_schema_is_in_sync():
    assert (static_dir() / "network.schema.json").read_text() == dump_json_schema()
    r = subprocess.run([sys.executable, "-m", "finegrain", "schema", "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_schema_describes_the_format():
    schema = json.loads(dump_json_schema())
    assert set(schema["required"]) == {"format", "version", "units", "links"}
    assert schema["additionalProperties"] is False
    unit = schema["$defs"]["Unit"]
    assert unit["properties"]["id"]["pattern"]
