"""A/B on one seed: two networks (or one under both arbitrations, or one with a level off) driven in lock-step
from the same seed and the same start, headless. Until their commands differ the two vehicles are in the same
state, so the first tick where the commands differ is where the networks part, and the decision there says why:
each behavior's votes into TURN CHOICES in A and in B, and the behavior whose change of votes flipped the winner.

``compare`` is what ``finegrain compare``, ``POST /api/compare`` and the UI's A/B report; it also says which of
the structural differences carried a signal before the first differing tick (a difference that never carried one
cannot have caused the parting).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from finegrain.model import Network, network_to_data, validate_network
from finegrain.sim.controller import NetworkController, network_episode
from finegrain.sim.env import VehicleEnv
from finegrain.sim.episode import EpisodeSettings

from .explain import Decision, explain
from .versions import diff

POSE_TOLERANCE_M = 0.05  # poses this far apart (or headings 0.5 degrees) differ
HEADING_TOLERANCE = math.radians(0.5)


def level_off(network: Network, level: int) -> Network:
    """``network`` with every behavior of ``level`` disabled (the comparison's "one network with a level off")."""
    data = network_to_data(network)
    found = False
    for b in data.get("behaviors", []):
        if b["level"] == level:
            b["enabled"], found = False, True
    if not found:
        levels = sorted({b["level"] for b in data.get("behaviors", [])})
        raise ValueError(f"level_off: {network.name!r} has no behavior of level {level} (levels {levels})")
    return validate_network(data)


def _decision(env: VehicleEnv, ctl: NetworkController) -> Decision:
    """What ``explain`` reads, off a controller after it acted (copies: the run goes on)."""
    e = ctl.engine
    return Decision(env.tick, e.steps, ctl.settings.arbitration, ctl.network, tuple(ctl.compiled.unit_ids),
                    e.activations.copy(), e.outputs.copy(), e.updated_at.copy(), ctl.updated_tick.copy(),
                    e.last_contributions().copy(), {})


def flipped_by(a: dict[str, Any], b: dict[str, Any]) -> tuple[str | None, float | None]:
    """The behavior whose change of votes between A and B moved the winner most, and its share of the change of
    the margin between the two winners (None when the winner is the same: the commands differ in speed)."""
    wa, wb = a["winner"], b["winner"]
    if wa is None or wb is None or wa["unit"] == wb["unit"]:
        return None, None
    rows_a = {r["unit"]: r for r in a["headings"]}
    rows_b = {r["unit"]: r for r in b["headings"]}
    ua, ub = wa["unit"], wb["unit"]
    behaviors = sorted(set(a["behaviors"]) | set(b["behaviors"]))

    def edge(rows: dict[str, Any], beh: str) -> float:  # how much ``beh`` favoured B's winner over A's
        return rows[ub]["votes"].get(beh, 0.0) - rows[ua]["votes"].get(beh, 0.0)
    change = {beh: edge(rows_b, beh) - edge(rows_a, beh) for beh in behaviors}
    total = sum(change.values())
    best = max(behaviors, key=lambda beh: (change[beh], beh))
    return best, (change[best] / total if total > 0 else None)


class _Signals:
    """The diff's links (``source -> target``) and units of one network, and the largest signal each carried:
    ``|O_source * W|`` for a link, ``|O|`` for a unit (indices found once; each tick one gather)."""

    def __init__(self, network: Network, links: set[str], units: set[str]):
        index = network.unit_index()
        picked = [(f"{lk.source} -> {lk.target}", index[lk.source], lk.weight) for lk in network.links
                  if f"{lk.source} -> {lk.target}" in links]
        picked += [(uid, index[uid], 1.0) for uid in sorted(units) if uid in index]
        self.keys = [k for k, _, _ in picked]
        self.source = np.array([i for _, i, _ in picked], dtype=np.intp)
        self.weight = np.array([w for _, _, w in picked], dtype=float)
        self.most = np.zeros(len(picked))

    def see(self, outputs: np.ndarray) -> None:
        np.maximum(self.most, np.abs(outputs[self.source] * self.weight), out=self.most)

    def carried(self) -> dict[str, float]:
        return dict(zip(self.keys, self.most.tolist(), strict=True))


def compare(a: Network, b: Network, seed: int, settings: EpisodeSettings | None = None,
            arbitration_b: str | None = None, engine_backend: str = "numpy") -> dict[str, Any]:
    """Run A and B on ``seed`` in lock-step (B under ``arbitration_b`` when given, else the settings') and report
    where they part and why, the structural diff, and both episodes' metrics."""
    settings = settings or EpisodeSettings()
    settings_b = replace(settings, arbitration=arbitration_b or settings.arbitration)
    env_a, ctl_a = network_episode(a, settings, engine_backend=engine_backend)
    env_b, ctl_b = network_episode(b, settings_b, engine_backend=engine_backend)
    d = diff(a, b)
    changed_links = {c.id for c in d.links.changed}
    signals_a = _Signals(a, set(d.links.removed) | changed_links, set(d.units.removed))
    signals_b = _Signals(b, set(d.links.added) | changed_links, set(d.units.added) | {c.id for c in d.units.changed})
    obs_a, _ = env_a.reset(seed=seed)
    obs_b, _ = env_b.reset(seed=seed)
    ctl_a.reset()
    ctl_b.reset()
    first_cmd = first_pose = None
    decisions = None
    done_a = done_b = False
    info_a: dict[str, Any] = {}
    info_b: dict[str, Any] = {}
    while not (done_a and done_b):
        act_a = ctl_a.act(obs_a) if not done_a else None
        act_b = ctl_b.act(obs_b) if not done_b else None
        if first_cmd is None and act_a is not None and act_b is not None:
            signals_a.see(ctl_a.engine.outputs)
            signals_b.see(ctl_b.engine.outputs)
            if not np.array_equal(act_a, act_b):
                first_cmd = env_a.tick
                decisions = (explain(_decision(env_a, ctl_a)), explain(_decision(env_b, ctl_b)))
        if act_a is not None:
            obs_a, _, term, trunc, info_a = env_a.step(act_a)
            done_a = term or trunc
        if act_b is not None:
            obs_b, _, term, trunc, info_b = env_b.step(act_b)
            done_b = term or trunc
        if first_pose is None and (done_a == done_b) and not (done_a and done_b and first_cmd is None):
            (xa, ya, ha), (xb, yb, hb) = env_a.pose, env_b.pose
            if math.dist((xa, ya), (xb, yb)) > POSE_TOLERANCE_M or abs(ha - hb) > HEADING_TOLERANCE:
                first_pose = env_a.tick
        if done_a != done_b and first_cmd is None:  # one ended, the other did not: they parted then
            first_cmd = env_a.tick if done_a else env_b.tick
    dt = settings.dt
    carried = signals_a.carried()
    for key, v in signals_b.carried().items():
        carried[key] = max(carried.get(key, 0.0), v)
    flipped, share = flipped_by(*decisions) if decisions else (None, None)
    metrics_a = {**info_a.get("metrics", {}), **ctl_a.episode_metrics()}
    metrics_b = {**info_b.get("metrics", {}), **ctl_b.episode_metrics()}
    return {
        "seed": seed, "scenario": settings.scenario, "difficulty": settings.difficulty,
        "arbitration_a": settings.arbitration, "arbitration_b": settings_b.arbitration,
        "first_command_difference": None if first_cmd is None else {"tick": first_cmd, "time_s": first_cmd * dt},
        "first_pose_difference": None if first_pose is None else {"tick": first_pose, "time_s": first_pose * dt},
        "flipped_by": flipped, "flipped_share": share,
        "decision_a": decisions[0] if decisions else None, "decision_b": decisions[1] if decisions else None,
        "a": metrics_a, "b": metrics_b, "diff": d.as_dict(),
        "carried_signal": sorted(k for k, v in carried.items() if v > 0.0),
        "silent": sorted(k for k, v in carried.items() if v == 0.0),
    }
