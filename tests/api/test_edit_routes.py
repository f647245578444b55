"""The REST API builds typed edits: named request bodies, an atomic batch route, the undo history."""

from __future__ import annotations


def test_every_request_body_is_a_named_schema_with_properties(client):
    spec = client.get("/openapi.json").json()
    components = spec["components"]["schemas"]
    bodies = 0
    for path, operations in spec["paths"].items():
        for method, op in operations.items():
            if "requestBody" not in op:
                continue
            schema = op["requestBody"]["content"]["application/json"]["schema"]
            union = schema.get("anyOf", []) + schema.get("oneOf", [])  # oneOf: a discriminated union
            refs = [schema] if "$ref" in schema else [s for s in union if "$ref" in s]
            assert refs, f"{method} {path}: a bare body {schema}"
            for ref in refs:
                name = ref["$ref"].rsplit("/", 1)[1]
                assert components[name].get("properties"), f"{method} {path}: {name} has no properties"
                bodies += 1
    assert bodies >= 14
    ops = components["EditBatch"]["properties"]["edits"]["items"]["discriminator"]["mapping"]
    assert {"add_unit", "patch_unit", "delete_unit", "add_link", "patch_link", "delete_link", "add_group",
            "add_behavior", "set_enabled", "replace_network"} <= set(ops)


def test_one_bad_edit_among_three_changes_nothing_and_is_named(client):
    before = client.get("/api/network")
    good = {"op": "patch_link", "source": "length.0", "target": "safe_trajectory.0", "weight": -0.5}
    cases = [
        ({"op": "patch_link", "source": "speed", "target": "movement", "weight": 2}, 422, "edits[1].weight"),
        ({"op": "delete_unit", "id": "nope"}, 404, "edits[1]"),
        ({"op": "add_link", "link": {"source": "speed", "target": "length.0", "weight": 1}}, 422, "edits[1]: "),
    ]
    for bad, status, where in cases:
        r = client.post("/api/edits", json={"edits": [good, bad, good]})
        assert r.status_code == status, r.text
        assert any(d["path"].startswith(where) for d in r.json()["detail"]), r.json()
        after = client.get("/api/network")
        assert after.headers["etag"] == before.headers["etag"] and after.json() == before.json()


def test_a_batch_is_one_revision_and_one_undo_step(client):
    r = client.post("/api/edits", json={"edits": [
        {"op": "add_unit", "unit": {"id": "probe"}},
        {"op": "add_link", "link": {"source": "probe", "target": "speed", "weight": -0.5}},
        {"op": "set_enabled", "behavior": "pursue_goal", "enabled": False}]})
    assert r.json() == {"revision": 1}
    h = client.get("/api/history").json()
    assert h["undo"][0]["text"] == "add compute unit probe; add link probe -> speed (-0.5); disable behavior " \
                                   "pursue_goal" and h["redo"] == []
    assert client.post("/api/undo").json() == {"revision": 2}
    assert "probe" not in {u["id"] for u in client.get("/api/network").json()["units"]}
    assert client.get("/api/history").json()["redo"][0]["ops"] == ["add_unit", "add_link", "set_enabled"]


def test_if_match_guards_a_batch(client):
    body = {"edits": [{"op": "add_unit", "unit": {"id": "probe"}}]}
    assert client.post("/api/edits", json=body, headers={"If-Match": '"5"'}).status_code == 412
    assert client.post("/api/edits", json=body, headers={"If-Match": '"0"'}).json() == {"revision": 1}


def test_groups_and_behaviors_have_patch_and_delete_routes(client):
    assert client.post("/api/groups", json={"id": "scratch"}).status_code == 200
    assert client.patch("/api/groups/scratch", json={"label": "SCRATCH"}).status_code == 200
    assert client.delete("/api/groups/scratch").status_code == 200
    assert client.delete("/api/groups/scratch").status_code == 404
    r = client.delete("/api/behaviors/pursue_goal")  # its groups still name it
    assert r.status_code == 422 and r.json()["detail"][0]["path"].startswith("groups[")
