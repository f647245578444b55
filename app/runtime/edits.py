"""Edits of a network as pure functions: each takes a valid network and returns a new one.

Every result is validated as a whole, so an edit either yields a valid
network or raises ``NetworkError`` (with paths into the edited network) and
the network it started from is untouched. ``EditError`` is for a request
that names something that does not exist (a 404, not a 422).
"""

from __future__ import annotations

from typing import Any

from app.build.paper import pursue_goal_fragment
from app.model import Network, NetworkError, Problem, merge_fragment, network_to_data, validate_network


class EditError(LookupError):
    """The edit names a unit, link or behavior that the network does not have."""


def _data(net: Network) -> dict[str, Any]:
    data = network_to_data(net)
    for key in ("behaviors", "groups", "units", "links"):
        data.setdefault(key, [])
    return data


def _find(items: list[dict], what: str, **key: str) -> int:
    for i, item in enumerate(items):
        if all(item.get(k) == v for k, v in key.items()):
            return i
    raise EditError(f"no {what} {' -> '.join(key.values())!r}")


def _object(value: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise NetworkError([Problem("", f"a {what} must be a JSON object, not {type(value).__name__}")])
    return value


def _patched(item: dict[str, Any], fields: Any, what: str) -> dict[str, Any]:
    """``item`` with ``fields`` over it; a field set to None is removed."""
    merged = {**item, **_object(fields, what)}
    return {k: v for k, v in merged.items() if v is not None}


def add(net: Network, kind: str, obj: dict[str, Any]) -> Network:
    """Append a unit, link, group or behavior (``kind`` is the list's name)."""
    data = _data(net)
    data[kind].append(_object(obj, kind[:-1]))
    return validate_network(data)


def patch_unit(net: Network, unit_id: str, fields: dict[str, Any]) -> Network:
    """Change fields of a unit; a field set to None is removed. Renaming (``id``) renames its links."""
    data = _data(net)
    i = _find(data["units"], "unit", id=unit_id)
    unit = data["units"][i] = _patched(data["units"][i], fields, "unit patch")
    if unit.get("id") != unit_id:
        for link in data["links"]:
            for end in ("source", "target"):
                if link[end] == unit_id:
                    link[end] = unit.get("id")
    return validate_network(data)


def delete_unit(net: Network, unit_id: str) -> Network:
    """Remove a unit and every link to or from it."""
    data = _data(net)
    i = _find(data["units"], "unit", id=unit_id)
    del data["units"][i]
    data["links"] = [l for l in data["links"] if unit_id not in (l["source"], l["target"])]
    return validate_network(data)


def patch_link(net: Network, source: str, target: str, fields: dict[str, Any]) -> Network:
    data = _data(net)
    i = _find(data["links"], "link", source=source, target=target)
    data["links"][i] = _patched(data["links"][i], fields, "link patch")
    return validate_network(data)


def delete_link(net: Network, source: str, target: str) -> Network:
    data = _data(net)
    del data["links"][_find(data["links"], "link", source=source, target=target)]
    return validate_network(data)


def patch_behavior(net: Network, behavior_id: str, fields: dict[str, Any]) -> Network:
    """Change a behavior's fields, e.g. ``{"enabled": false}`` to switch a level of competence off."""
    data = _data(net)
    i = _find(data["behaviors"], "behavior", id=behavior_id)
    data["behaviors"][i] = _patched(data["behaviors"][i], fields, "behavior patch")
    return validate_network(data)


def add_fragment(net: Network, fragment: dict[str, Any]) -> Network:
    """Merge a fragment (behaviors, groups, units, links), validated as a whole."""
    frag = {"format": "finegrain.fragment", "version": 1, **_object(fragment, "fragment")}
    return merge_fragment(net, frag)


def add_template(net: Network, template: str, params: dict[str, Any]) -> Network:
    """Add a behavior from a named template. ``pursue_goal`` takes ``k`` and ``span_deg``
    (default: the network's own ``meta.headings_deg``)."""
    if template != "pursue_goal":
        raise NetworkError([Problem("template", f"unknown template {template!r} (available: pursue_goal)")])
    heads = (net.meta or {}).get("headings_deg") or []
    allowed = {"k", "span_deg"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise NetworkError([Problem(f"params.{unknown[0]}", "unknown parameter (pursue_goal takes k, span_deg)")])
    k = params.get("k", len(heads) or 15)
    span = params.get("span_deg", max((abs(h) for h in heads), default=70))
    if isinstance(k, bool) or not isinstance(k, int) or k < 2:
        raise NetworkError([Problem("params.k", f"expected an integer of at least 2, got {k!r}")])
    if isinstance(span, bool) or not isinstance(span, (int, float)) or not 0 < span <= 180:
        raise NetworkError([Problem("params.span_deg", f"expected a number in (0, 180], got {span!r}")])
    return merge_fragment(net, pursue_goal_fragment(k, float(span)))
