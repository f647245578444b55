"""Fuzzing: whatever comes in through the loader, the CLI or the REST API, the outcome is a valid network
or our own validation error: never another exception, never a 5xx. Inputs are arbitrary JSON, and JSON
generated from the network's own JSON Schema (hypothesis-jsonschema); schemathesis runs the OpenAPI schema."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis_jsonschema import from_schema
from schemathesis.specs.openapi.checks import positive_data_acceptance

from finegrain import cli
from finegrain.api.app import create_app
from finegrain.api.security import Access
from finegrain.model import (
    Network,
    NetworkError,
    NetworkStore,
    load_network,
    network_json_schema,
    parse_json,
    parse_network,
    validate_network,
)
from finegrain.runtime import Runtime

from .strategies import examples

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "networks" / "paper.json"
FUZZ = settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                          HealthCheck.function_scoped_fixture])

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=5),
    max_leaves=30)
KEYS = ["format", "version", "units", "links", "groups", "behaviors", "id", "kind", "source", "target", "weight",
        "activation", "output", "fn", "update_on", "tag", "group", "level", "enabled", "position", "meta"]
# Objects shaped like networks: the format's keys with arbitrary values, so the fuzz gets past the first checks.
network_like = st.fixed_dictionaries(
    {"format": st.sampled_from(["finegrain.network", "finegrain.fragment", "x"]),
     "version": st.sampled_from([1, 0, 2, "1"])},
    optional={k: json_values | st.lists(st.dictionaries(st.sampled_from(KEYS), json_values, max_size=6), max_size=4)
              for k in KEYS if k not in ("format", "version")})
schema_networks = from_schema(network_json_schema())


def _outcome(fn, *args):
    """'ok' or 'refused' (our own error); anything else propagates and fails the test."""
    try:
        result = fn(*args)
    except NetworkError as err:
        assert err.problems and all(isinstance(p.message, str) for p in err.problems)
        return "refused"
    assert isinstance(result, Network)
    return "ok"


@pytest.mark.slow
@FUZZ
@given(st.one_of(json_values, network_like, schema_networks))
def test_the_loader_gives_a_network_or_our_error(data):
    _outcome(validate_network, data)
    text = json.dumps(data, allow_nan=True)
    _outcome(parse_network, text)
    _outcome(parse_network, text.encode("utf-8")[: max(1, len(text) // 2)])  # cut short


@FUZZ
@given(st.binary(max_size=200) | st.text(max_size=200))
def test_arbitrary_bytes_are_parsed_or_refused(raw):
    try:
        parse_json(raw)
    except NetworkError:
        pass


@pytest.mark.slow
@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(network_like, schema_networks, json_values))
def test_the_cli_validates_or_refuses_with_exit_1_and_no_traceback(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("fuzz") / "net.json"
    path.write_text(json.dumps(data, allow_nan=True))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["validate", str(path)])
    assert code in (0, 1), err.getvalue()
    assert "Traceback" not in err.getvalue()
    if code == 1:
        assert err.getvalue().strip()


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    rt = Runtime(load_network(PAPER), playing=False, store=NetworkStore(tmp_path_factory.mktemp("saves"))).start()
    app = create_app(rt, access=Access(frozenset({"testserver", "127.0.0.1"})))
    with TestClient(app) as client:
        yield client, app, rt
    rt.stop()


@pytest.mark.slow
@FUZZ
@given(data=st.one_of(network_like, schema_networks, json_values), route=st.sampled_from(
    [("PUT", "/api/network"), ("POST", "/api/units"), ("POST", "/api/links"), ("POST", "/api/groups"),
     ("POST", "/api/behaviors"), ("PATCH", "/api/units/speed"), ("PATCH", "/api/links/chosen_safe_path_value/speed"),
     ("PATCH", "/api/behaviors/pursue_goal"), ("PUT", "/api/sim/settings"), ("POST", "/api/network/save")]))
def test_rest_bodies_never_get_a_5xx_and_a_refusal_changes_nothing(api, data, route):
    client, _, _ = api
    before = client.get("/api/network")
    r = client.request(route[0], route[1], content=json.dumps(data, allow_nan=True),
                       headers={"Content-Type": "application/json"})
    assert r.status_code < 500, r.text
    if r.status_code >= 400:
        assert r.json()["detail"][0]["message"]
        after = client.get("/api/network")
        assert after.headers["etag"] == before.headers["etag"] and after.json() == before.json()
    elif route == ("PUT", "/api/network"):
        client.put("/api/network", json=before.json())  # back to the paper network for the next example


# --- schemathesis, from the app's own OpenAPI schema ------------------------------------------------------

_RT = Runtime(load_network(PAPER), playing=False)
_APP = create_app(_RT, access=Access(frozenset({"testserver", "127.0.0.1", "localhost"})))
schema = schemathesis.openapi.from_asgi("/openapi.json", _APP)


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=examples(25), deadline=None, suppress_health_check=list(HealthCheck))
def test_every_operation_answers_without_5xx_and_matches_its_schema(case):
    # Bodies valid by the OpenAPI schema may still break the network's rules between objects (a link to a unit
    # that does not exist, an update_on tag no input emits), which JSON Schema cannot say: 422 is right then.
    case.call_and_validate(excluded_checks=[positive_data_acceptance])
