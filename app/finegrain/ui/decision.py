"""The decision view: why the vehicle turned where it did, as DAMN's arbiter view over the vehicle in the field.

A polar fan, drawn at the pose of the VMT the decision was taken on: along
each heading of the fan, the votes into TURN CHOICES stacked by behavior
(level of competence) from a base circle, positive outward and negative
inward, each behavior in its color; a gold diamond at the winner's total, a
grey one at the runner-up's. A fan over the field rather than stacked bars
in a panel: the headings are directions in the world, so the votes sit on
the obstacles and the goal that caused them, and the eye reads "level 1
pushes away from this rock, PURSUE GOAL pulls toward the goal" in one look.
The exact numbers (winner, runner-up, margin, the heading that would win
without each behavior, what drove SPEED) are in the "Decision" folder beside
it, and served as ``GET /api/explain``.

The fan is redrawn when the decision changes (a new update of TURN CHOICES,
an edit, a clamp), the text a few times a second (speed changes every tick).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from finegrain.runtime import Snapshot, explain

from .controls import plain

BASE_M = 6.0  # radius of the fan's zero circle, m
SCALE_M = 6.0  # metres per unit of vote
BEHAVIOR_COLORS = [(40, 120, 210), (230, 120, 20), (40, 160, 80), (170, 60, 170), (200, 50, 50), (20, 150, 160)]
WINNER, RUNNER_UP, ZERO = (230, 170, 0), (120, 120, 120), (150, 150, 150)
_HIDDEN = np.full((1, 2, 3), -1000.0, dtype=np.float32)
_Z = 0.15


def fan_segments(out: dict, pose: tuple[float, float, float], colors: dict[str, tuple[int, int, int]]):
    """The fan's line segments (N, 2, 3) and colors (N, 2, 3), and the winner's and runner-up's tips (x, y)."""
    x, y, a = pose
    segs, cols, tips = [], [], {}
    for h in out["headings"]:
        if h["heading_deg"] is None:
            continue
        d = np.array([math.cos(a + math.radians(h["heading_deg"])), math.sin(a + math.radians(h["heading_deg"]))])
        up, down = BASE_M, BASE_M
        for b in out["behaviors"]:
            v = h["votes"].get(b, 0.0)
            if v >= 0:
                r0, r1, up = up, up + v * SCALE_M, up + v * SCALE_M
            else:
                r0, r1, down = down, max(0.5, down + v * SCALE_M), max(0.5, down + v * SCALE_M)
            segs.append([(x + r0 * d[0], y + r0 * d[1], _Z), (x + r1 * d[0], y + r1 * d[1], _Z)])
            cols.append([colors[b], colors[b]])
        tip = BASE_M + h["total"] * SCALE_M
        tips[h["unit"]] = (x + tip * d[0], y + tip * d[1])
    if not segs:
        return _HIDDEN, np.zeros((1, 2, 3), dtype=np.uint8), tips
    return np.array(segs, dtype=np.float32), np.array(cols, dtype=np.uint8), tips


def decision_text(out: dict, colors: dict[str, tuple[int, int, int]]) -> str:
    """The "Decision" folder's markdown: winner, runner-up, margin, counterfactuals, what drove SPEED."""
    w, r = out["winner"], out["runner_up"]
    swatch = lambda c: f"<span style='color:rgb{c}'>&#9632;</span>"  # noqa: E731
    lines = [f"**tick {out['tick']}** ({out['arbitration']})"]
    if w is None:
        lines.append("*no decision yet*")
    else:
        lines.append(f"winner **{w['heading_deg']:+g} deg** (total {w['total']:+.3f})")
        if r is not None:
            lines.append(f"runner-up {r['heading_deg']:+g} deg ({r['total']:+.3f}), margin **{out['margin']:.3f}**")
        for b, h in out["without"].items():
            same = h == w["heading_deg"]
            lines.append(f"{swatch(colors[b])} without {plain(b)}: {h:+g} deg" + (" (same)" if same else
                                                                                   " **(flips)**"))
    sp = out.get("speed")
    if sp:
        path = " &larr; ".join(f"{plain(c['unit'])} {c['output']:+.2f}" for c in sp["chain"])
        lines.append(f"speed {sp['output']:.2f}: {path}")
    if out.get("note"):
        lines.append(f"*{plain(out['note'])}*")
    return "  \n".join(lines)


class DecisionView:
    """The fan in the field (shared by all browsers) and the "Decision" folder's text."""

    def __init__(self, server: viser.ViserServer, gui: viser.GuiApi):
        self.server = server
        self._fan = server.scene.add_line_segments("/decision/fan", _HIDDEN, ZERO, thickness=5.0,
                                                   thickness_units="screen")
        self._zero = server.scene.add_point_cloud("/decision/zero", points=_HIDDEN[0, :1], colors=ZERO,
                                                  point_size=0.35, point_shape="circle")
        self._tips = server.scene.add_point_cloud("/decision/tips", points=_HIDDEN[0, :1], colors=WINNER,
                                                  point_size=1.0, point_shape="diamond")
        with gui.add_folder("Decision"):
            self.show = gui.add_checkbox("Show the decision fan", initial_value=True)
            self._text = gui.add_markdown("*no decision yet*")
        self._key: tuple | None = None
        self.last: dict | None = None  # the explanation drawn last

    @property
    def text(self) -> str:
        return self._text.content

    def _colors(self, behaviors: list[str], snap: Snapshot) -> dict[str, tuple[int, int, int]]:
        order = [b.id for b in snap.network.behaviors]
        return {b: BEHAVIOR_COLORS[(order.index(b) if b in order else len(order)) % len(BEHAVIOR_COLORS)]
                for b in behaviors}

    def draw(self, snap: Snapshot, text: bool = True) -> None:
        """The fan when the decision changed; the text when ``text`` (a few times a second)."""
        group = ((snap.network.meta or {}).get("arbitration") or {}).get("fusion_group") or "turn_choices"
        fusion = [i for i, u in enumerate(snap.network.units) if u.group == group]
        key = (id(snap.network), tuple(snap.updated_at[fusion].tolist()) if len(snap.updated_at) else (),
               tuple(sorted(snap.clamps.items())), bool(self.show.value), snap.vmt and tuple(snap.vmt["pose"]))
        if key == self._key and not text:
            return
        if len(snap.updated_at) != len(snap.unit_ids):  # a state without what the last updates used
            if text:
                self._text.content = "*no votes known for this state*"
            return
        out = explain(snap)
        colors = self._colors(out["behaviors"], snap)
        if key != self._key:
            self._key = key
            self._draw_fan(out, snap, colors)
        if text:
            self._text.content = decision_text(out, colors)
        self.last = out

    def _draw_fan(self, out: dict, snap: Snapshot, colors) -> None:
        if not self.show.value or out["winner"] is None:
            self._fan.points, self._zero.points, self._tips.points = _HIDDEN, _HIDDEN[0, :1], _HIDDEN[0, :1]
            return
        pose = tuple(snap.vmt["pose"]) if snap.vmt else snap.pose
        segs, cols, tips = fan_segments(out, pose, colors)
        self._fan.points, self._fan.colors = segs, cols
        x, y, a = pose
        heads = [math.radians(h["heading_deg"]) + a for h in out["headings"] if h["heading_deg"] is not None]
        self._zero.points = np.array([(x + BASE_M * math.cos(h), y + BASE_M * math.sin(h), _Z) for h in heads],
                                     dtype=np.float32)
        marks = [(out["winner"]["unit"], WINNER)] + ([(out["runner_up"]["unit"], RUNNER_UP)] if out["runner_up"]
                                                      else [])
        self._tips.points = np.array([(*tips[u], _Z + 0.05) for u, _ in marks], dtype=np.float32)
        self._tips.colors = np.array([c for _, c in marks], dtype=np.uint8)
