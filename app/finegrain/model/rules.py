"""The rules of format v1 that relate one object to another.

Each problem names the offending object and field by its path in the file
(``units[12].update_on[0]``) so that a user can find it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .schema import Network


@dataclass(frozen=True)
class Problem:
    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class NetworkRuleViolation(ValueError):
    """Raised by ``Network``'s validator; carries every problem found."""

    def __init__(self, problems: list[Problem]):
        super().__init__("; ".join(map(str, problems)))
        self.problems = problems


def _duplicates(kind: str, ids: list[str]) -> list[Problem]:
    if len(set(ids)) == len(ids):  # the common case, at C speed
        return []
    first: dict[str, int] = {}
    problems = []
    for i, ident in enumerate(ids):
        if ident in first:
            problems.append(Problem(f"{kind}[{i}].id", f"{ident!r} is already the id of {kind}[{first[ident]}]"))
        else:
            first[ident] = i
    return problems


def rule_violations(net: "Network", links: bool = True) -> list[Problem]:
    """Every broken rule; ``links``: also the rules between links and units (else the caller checks them)."""
    problems: list[Problem] = []
    problems += _duplicates("behaviors", [b.id for b in net.behaviors])
    problems += _duplicates("groups", [g.id for g in net.groups])
    problems += _duplicates("units", [u.id for u in net.units])

    behavior_ids = {b.id for b in net.behaviors}
    group_ids = {g.id for g in net.groups}
    for i, g in enumerate(net.groups):
        if g.behavior is not None and g.behavior not in behavior_ids:
            problems.append(Problem(f"groups[{i}].behavior", f"no behavior has the id {g.behavior!r}"))

    emitted = net.input_tags()
    # wta units of one group must share update_on (as sets): first one seen is the reference.
    wta_gate: dict[str, tuple[int, frozenset[str] | None]] = {}
    for i, u in enumerate(net.units):
        at = f"units[{i}]"
        if u.group is not None and u.group not in group_ids:
            problems.append(Problem(f"{at}.group", f"no group has the id {u.group!r}"))
        if u.is_input:
            for name in ("activation", "output", "update_on"):
                if getattr(u, name) is not None:
                    problems.append(Problem(f"{at}.{name}", f"an input unit has no {name} (only compute units do)"))
            continue
        if u.tag is not None:
            problems.append(Problem(f"{at}.tag", "a compute unit emits no tag of its own (only input units do)"))
        if u.update_on is not None:
            seen: set[str] = set()
            for k, tag in enumerate(u.update_on):
                if tag in seen:
                    problems.append(Problem(f"{at}.update_on[{k}]", f"tag {tag!r} is repeated"))
                elif tag not in emitted:
                    problems.append(Problem(f"{at}.update_on[{k}]", f"tag {tag!r} is emitted by no input unit"))
                seen.add(tag)
        if u.output is not None and u.output.fn == "piecewise":
            xs = [p[0] for p in u.output.points]
            for k, x in enumerate(xs):
                if not -1 <= x <= 1:
                    problems.append(Problem(f"{at}.output.points[{k}][0]", f"x = {x} is outside [-1, 1]"))
                if k and x <= xs[k - 1]:
                    problems.append(
                        Problem(f"{at}.output.points[{k}][0]",
                                f"x = {x} does not increase strictly (previous x = {xs[k - 1]})")
                    )
        if u.activation == "wta":
            if u.group is None:
                problems.append(Problem(f"{at}.activation",
                                        "a 'wta' unit must belong to a group (it competes within it)"))
                continue
            gate = frozenset(u.update_on) if u.update_on is not None else None
            if u.group in wta_gate:
                j, ref = wta_gate[u.group]
                if gate != ref:
                    problems.append(
                        Problem(
                            f"{at}.update_on",
                            f"'wta' units of group {u.group!r} must share update_on; units[{j}] has "
                            f"{sorted(ref) if ref is not None else 'none'}",
                        )
                    )
            else:
                wta_gate[u.group] = (i, gate)

    if links:
        problems += _link_violations(net)
    return problems


def _link_violations(net: "Network") -> list[Problem]:
    """Links to or from missing units, into input units, and repeated links: checked on sets first,
    link by link (for the paths and messages) only when a set check finds something."""
    sources = [link.source for link in net.links]
    targets = [link.target for link in net.links]
    ids = {u.id for u in net.units}
    inputs = {u.id for u in net.units if u.is_input}
    target_set = set(targets)
    if (ids.issuperset(sources) and ids.issuperset(target_set) and inputs.isdisjoint(target_set)
            and len(set(zip(sources, targets, strict=True))) == len(sources)):
        return []
    problems: list[Problem] = []
    kinds = {u.id: u.kind for u in net.units}
    seen_links: dict[tuple[str, str], int] = {}
    for i, link in enumerate(net.links):
        at = f"links[{i}]"
        if link.source not in kinds:
            problems.append(Problem(f"{at}.source", f"no unit has the id {link.source!r}"))
        if link.target not in kinds:
            problems.append(Problem(f"{at}.target", f"no unit has the id {link.target!r}"))
        elif kinds[link.target] == "input":
            problems.append(Problem(f"{at}.target", f"{link.target!r} is an input unit; links cannot end at one"))
        key = (link.source, link.target)
        if key in seen_links:
            problems.append(Problem(at, f"links[{seen_links[key]}] already links {link.source!r} to {link.target!r}"))
        else:
            seen_links[key] = i
    return problems
