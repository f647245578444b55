"""static/network-format.md in step with the code: every field it names is in the JSON Schema, and every field
of the schema is named there. A field is named as a path in backticks: `network.name`, `units[].update_on`,
`units[].output.gain`, `fragment.links`."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from finegrain.model import Fragment, network_json_schema
from finegrain.resources import static_dir

DOC = static_dir() / "network-format.md"
ROOTS = ("network", "fragment", "behaviors[]", "groups[]", "units[]", "links[]")
NAMED = re.compile(r"`((?:network|fragment)\.[a-z_]+(?:\.[a-z_]+)*|(?:behaviors|groups|units|links)\[\]"
                   r"(?:\.[a-z_]+)+)`")
FREE_FORM = "meta"  # an object of anything: its keys are not fields of the format


def _named() -> set[str]:
    return set(NAMED.findall(DOC.read_text()))


def _alternatives(schema: dict, defs: dict) -> list[dict]:
    """The object schemas a value may be: through $ref, anyOf, oneOf and allOf."""
    if "$ref" in schema:
        return _alternatives(defs[schema["$ref"].rsplit("/", 1)[1]], defs)
    out = [schema]
    for key in ("anyOf", "oneOf", "allOf"):
        for sub in schema.get(key, []):
            out += _alternatives(sub, defs)
    return out


def _properties(schema: dict, defs: dict) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for alt in _alternatives(schema, defs):
        props.update(alt.get("properties", {}))
    return props


def _items(schema: dict, defs: dict) -> dict | None:
    for alt in _alternatives(schema, defs):
        if alt.get("type") == "array" and isinstance(alt.get("items"), dict):
            return alt["items"]
    return None


def _schemas() -> dict[str, tuple[dict, dict]]:
    net = network_json_schema()
    frag = Fragment.model_json_schema()
    return {"network": (net, net.get("$defs", {})), "fragment": (frag, frag.get("$defs", {}))}


def _resolve(path: str) -> bool:
    """Whether ``path`` names a field of the schema."""
    schemas = _schemas()
    root, _, rest = path.partition(".")
    if root in schemas:
        schema, defs = schemas[root]
    else:  # units[] ...: an item of the network's list
        schema, defs = schemas["network"]
        schema = _items(_properties(schema, defs)[root[:-2]], defs)
    for part in rest.split("."):
        props = _properties(schema, defs)
        if part not in props:
            return False
        schema = props[part]
    return True


def _every_field() -> set[str]:
    """Every field of the schema as the document writes it (the objects of lists as ``units[]``)."""
    out: set[str] = set()
    for root, (schema, defs) in _schemas().items():
        for name, sub in _properties(schema, defs).items():
            out.add(f"{root}.{name}")
            items = _items(sub, defs)
            if root == "network" and items is not None and _properties(items, defs):
                stack = [(f"{name}[]", items)]
                while stack:
                    prefix, s = stack.pop()
                    for field, fs in _properties(s, defs).items():
                        out.add(f"{prefix}.{field}")
                        if field != FREE_FORM and _properties(fs, defs):
                            stack.append((f"{prefix}.{field}", fs))
    return out


def test_every_field_the_document_names_is_in_the_schema():
    named = _named()
    assert len(named) > 40
    assert sorted(p for p in named if not _resolve(p)) == []


def test_every_field_of_the_schema_is_in_the_document():
    assert sorted(_every_field() - _named()) == []


def test_the_checker_sees_a_wrong_name():
    assert _resolve("units[].update_on") and _resolve("units[].output.points") and _resolve("fragment.meta")
    assert not _resolve("units[].updates_on") and not _resolve("links[].weight.x") and not _resolve("network.tags")


def test_the_landing_page_links_the_document_and_serves_it(tmp_path):
    from finegrain.api.app import create_app
    from finegrain.model import NetworkStore, load_network
    from finegrain.runtime import Runtime

    assert 'href="/network-format.md"' in (static_dir() / "index.html").read_text()
    paper = Path(__file__).resolve().parents[2] / "networks" / "paper.json"
    rt = Runtime(load_network(paper), playing=False, store=NetworkStore(tmp_path)).start()
    try:
        with TestClient(create_app(rt), base_url="http://127.0.0.1") as c:
            r = c.get("/network-format.md")
    finally:
        rt.stop()
    assert r.status_code == 200 and r.text == DOC.read_text()
    assert r.headers["content-type"].startswith("text/") and "charset=utf-8" in r.headers["content-type"]


def test_the_readme_links_nothing_outside_the_repository():
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    targets = re.findall(r"\]\(([^)]+)\)", readme)
    assert "static/network-format.md" in targets
    assert [t for t in targets if t.startswith(("../", "/")) or "shared/" in t] == []
