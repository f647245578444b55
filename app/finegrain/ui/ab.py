"""The A/B view: B beside the running network (A) on one seed, in lock-step (``Runtime.open_ab``).

On the field, B's vehicle is a ghost (a translucent box) with its own trail and chosen heading, drawn at the
tick the page shows, so the one timeline scrubs both (going back there goes back in both). In the shared
panel's "A/B" folder: what B is (the other arbitration, or a level of competence off), the first tick where
the commands differ and the first where the poses do, and there both decisions side by side: each behavior's
votes into TURN CHOICES at A's winner and at B's, the winner and the margin in A and in B, and the behavior
whose change of votes flipped the winner, with its share; then the structural diff, listed (those that carried
a signal before the networks parted marked) and drawn on the network canvas, one style a kind of difference,
with its legend. "Go to the first difference" shows that tick on the timeline.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser

from finegrain.model import Network
from finegrain.runtime import Runtime, Snapshot

from .commands import send
from .layout import SCALE
from .text import plain
from .timeline import Timeline, trail_of

GHOST, GHOST_TRAIL = (150, 60, 190), (190, 140, 220)
ADDED, REMOVED, REWEIGHTED, CHANGED = (30, 170, 60), (220, 40, 40), (240, 150, 0), (150, 60, 190)
DIFF_STYLES = (("added", ADDED), ("removed", REMOVED), ("re-weighted", REWEIGHTED), ("changed unit", CHANGED))
_HIDDEN = np.full((1, 2, 3), -1000.0, dtype=np.float32)
_FLAT: dict[str, Any] = dict(material="toon3", cast_shadow=False, receive_shadow=False)
RING_SIDES = 16
REPORT_EVERY = 10  # frames between reads of the comparison (it changes only where the two part)
B_CHOICES = ("the other arbitration", "level 1 off", "level 2 off", "level 3 off")


def _yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#%02x%02x%02x" % rgb


def legend_html() -> str:
    """The canvas legend: one swatch a kind of difference, the ghost's color."""
    items = [f"<span style='color:{_hex(c)}'>&#9632;</span> {name}" for name, c in DIFF_STYLES]
    items.append(f"<span style='color:{_hex(GHOST)}'>&#9632;</span> B's vehicle (ghost) and trail")
    return "<div style='font-size:12px;margin:0 8px'>" + " &nbsp; ".join(items) + "</div>"


def _votes(decision: dict, heading_unit: str | None) -> dict[str, float]:
    row = next((h for h in decision["headings"] if h["unit"] == heading_unit), None)
    return {} if row is None else row["votes"]


def decisions_markdown(info: dict[str, Any]) -> str:
    """Both decisions at the first command difference: winner and margin of each, and per behavior its votes at
    A's winner and at B's, in A and in B; the behavior that flipped the winner."""
    da, db = info["decision_a"], info["decision_b"]
    if da is None or db is None:
        return ""
    wa, wb = da["winner"] or {}, db["winner"] or {}

    def deg(w: dict) -> str:
        return "none" if not w else f"{w['heading_deg']:+.0f} deg"
    lines = ["| | A | B |", "|---|---|---|", f"| winner | {deg(wa)} | {deg(wb)} |",
             f"| margin | {_num(da['margin'])} | {_num(db['margin'])} |", "",
             f"votes into TURN CHOICES at A's winner ({deg(wa)}) / B's winner ({deg(wb)}):", "",
             "| behavior | A | B |", "|---|---|---|"]
    va_a, va_b = _votes(da, wa.get("unit")), _votes(da, wb.get("unit"))
    vb_a, vb_b = _votes(db, wa.get("unit")), _votes(db, wb.get("unit"))
    for beh in sorted(set(da["behaviors"]) | set(db["behaviors"])):
        lines.append(f"| {plain(beh)} | {va_a.get(beh, 0.0):+.3f} / {va_b.get(beh, 0.0):+.3f} "
                     f"| {vb_a.get(beh, 0.0):+.3f} / {vb_b.get(beh, 0.0):+.3f} |")
    if info["flipped_by"]:
        share = "" if info["flipped_share"] is None else f" ({100 * info['flipped_share']:.0f} % of the change)"
        lines += ["", f"**flipped by {plain(info['flipped_by'])}**{share}"]
    else:
        lines += ["", "the same heading won in both: the commands differ in speed"]
    return "\n".join(lines)


def _num(v: float | None) -> str:
    return "none" if v is None else f"{v:.3f}"


def diff_lines(d: dict[str, Any], carried: set[str]) -> list[str]:
    """One line per difference, those that carried a signal before the networks parted marked."""
    out = []
    for kind in ("behaviors", "groups", "units", "links"):
        k = d.get(kind) or {}
        name = kind[:-1]
        out += [f"+ {name} {plain(i)}" for i in k.get("added", [])]
        out += [f"- {name} {plain(i)}" for i in k.get("removed", [])]
        for c in k.get("changed", []):
            fields = ", ".join(f"{f} {a!r} → {b!r}" for f, (a, b) in c["fields"].items())
            out.append(f"~ {name} {plain(c['id'])}: {plain(fields)}")
    return [line + (" *(carried a signal)*" if line.split(":")[0][2:].split(" ", 1)[-1] in carried else "")
            for line in out]


def branches_markdown(branches: list[dict[str, Any]]) -> str:
    """The episode's branches as a small tree: the run going on (the trunk) and each future a rewind left."""
    if not branches:
        return "*branches: none yet (going back and resuming keeps the future it drops as one)*"
    rows = [f"{'└' if k == len(branches) - 1 else '├'} {plain(b['name'])}: forked at tick {b['fork_tick']}, "
            f"to tick {b['last_tick']}" for k, b in enumerate(branches)]
    return "**branches** of this episode  \n● the run now  \n" + "  \n".join(rows)


def report_markdown(info: dict[str, Any] | None) -> str:
    if info is None:
        return "*no A/B open: pick B and open one (a new episode of the seed, B beside A)*"
    first, pose = info["first_command_difference"], info["first_pose_difference"]
    head = f"**A: the running network, B: {plain(info['label'])}**, from tick {info['from_tick']}  \n"
    if first is None:
        head += f"the commands have not differed yet (B at tick {info['b_last_tick']})"
    else:
        apart = "not yet" if pose is None else f"from tick {pose['tick']}"
        head += (f"**commands first differ at tick {first['tick']}** ({first['time_s']:.2f} s); poses apart: "
                 f"{apart}")
    lines = diff_lines(info["diff"], set(info["carried_signal"]))
    listed = "\n".join(f"- {line}" for line in lines[:12]) or "- none: the same network"
    more = f"\n- (and {len(lines) - 12} more)" if len(lines) > 12 else ""
    return f"{head}\n\n{decisions_markdown(info)}\n\n**structural diff** (A → B):\n\n{listed}{more}"


def diff_segments(d: dict[str, Any], net_a: Network, positions: np.ndarray,
                  index: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
    """The diff on the canvas: links added, removed and re-weighted as segments in their styles, the units of a
    changed behavior or unit (and added or removed units) ringed; drawn where A's layout has their ends."""
    segs: list[tuple[np.ndarray, np.ndarray]] = []
    cols: list[tuple[int, int, int]] = []

    def link(key: str, color) -> None:
        src, _, tgt = key.partition(" -> ")
        if src in index and tgt in index:
            segs.append((positions[index[src]], positions[index[tgt]]))
            cols.append(color)
    links = d.get("links") or {}
    for key in links.get("added", []):
        link(key, ADDED)
    for key in links.get("removed", []):
        link(key, REMOVED)
    for c in links.get("changed", []):
        link(c["id"], REWEIGHTED)
    rings: dict[str, tuple[int, int, int]] = {}
    behaviors = {c["id"] for c in (d.get("behaviors") or {}).get("changed", [])}
    group_of = {g.id: g.behavior for g in net_a.groups}
    for u in net_a.units:
        if u.group is not None and group_of.get(u.group) in behaviors:
            rings[u.id] = CHANGED
    units = d.get("units") or {}
    rings.update({c["id"]: CHANGED for c in units.get("changed", [])})
    rings.update({uid: REMOVED for uid in units.get("removed", [])})
    rings.update({uid: ADDED for uid in units.get("added", [])})
    angles = np.linspace(0, 2 * math.pi, RING_SIDES + 1)
    circle = SCALE * 0.55 * np.c_[np.cos(angles), np.sin(angles)]
    for uid, color in rings.items():
        if uid in index:
            ring = positions[index[uid]] + circle
            segs += list(zip(ring[:-1], ring[1:], strict=True))
            cols += [color] * RING_SIDES
    if not segs:
        return _HIDDEN, np.zeros((1, 2, 3), dtype=np.uint8)
    pts = np.array([[[a[0], a[1], 0.2], [b[0], b[1], 0.2]] for a, b in segs], dtype=np.float32)
    return pts, np.repeat(np.array(cols, dtype=np.uint8)[:, None, :], 2, axis=1)


class AbView:
    """The "A/B" folder of the shared panel, B's ghost on the field and the diff on the network canvas."""

    def __init__(self, server: viser.ViserServer, runtime: Runtime, timeline: Timeline):
        self.server, self.runtime, self.timeline = server, runtime, timeline
        gui = server.gui
        with gui.add_folder("A/B", expand_by_default=False):
            self.b_choice = gui.add_dropdown("B is", B_CHOICES, initial_value=B_CHOICES[0],
                                             hint="B runs beside the running network (A) from the same seed")
            self.seed = gui.add_number("A/B seed", initial_value=runtime.snapshot().seed, min=0, step=1)
            self.open_button = gui.add_button("Open A/B")
            self.first_button = gui.add_button("Go to the first difference", disabled=True)
            self.close_button = gui.add_button("Close A/B", disabled=True)
            self.tree = gui.add_markdown(branches_markdown([]))
            self.branch = gui.add_dropdown("Branch", ("(none yet)",), hint="a future a rewind left")
            self.branch_button = gui.add_button("A/B: now against this branch", disabled=True)
            self.report = gui.add_markdown(report_markdown(None))
            self.legend = gui.add_html(legend_html())
        self.open_button.on_click(lambda e: send(e.client, self.open, "open A/B"))
        self.first_button.on_click(lambda e: send(e.client, self.go_to_first, "go to the first difference"))
        self.close_button.on_click(lambda e: send(e.client, self.close, "close A/B"))
        self.branch_button.on_click(lambda e: send(e.client, self.open_branch, "A/B against the branch"))
        scene = server.scene
        self._ghost = scene.add_box("/ab/ghost", color=GHOST, dimensions=(2.5, 1.5, 0.6), opacity=0.45,
                                    position=(0.0, 0.0, -1000.0), **_FLAT)
        self._trail = scene.add_point_cloud("/ab/trail", points=_HIDDEN[0, :1], colors=GHOST_TRAIL, point_size=0.8,
                                            point_shape="circle")
        self._heading = scene.add_line_segments("/ab/heading", _HIDDEN, GHOST, thickness=3.0,
                                                thickness_units="screen")
        self._diff = scene.add_line_segments("/ab/diff", _HIDDEN, REWEIGHTED, thickness=3.0,
                                             thickness_units="screen")
        self._frame = 0
        self._read_now = True  # read the comparison at the next frame (an A/B opened or closed)
        self._info: dict[str, Any] | None = None
        self._shown: tuple | None = None  # (serial, first difference, b's last tick) of the report shown
        self._drawn_diff: tuple | None = None
        self._drawn_tick: tuple | None = None
        self._branches: tuple[str, ...] = ()

    # --- commands (viser's threads) -------------------------------------------------------------

    def open(self) -> dict[str, Any]:
        """An A/B of the seed field with B as the dropdown says."""
        choice = str(self.b_choice.value)
        seed = int(self.seed.value)
        if choice == B_CHOICES[0]:
            other = "priority" if self.runtime.snapshot().arbitration == "fusion" else "fusion"
            info = self.runtime.open_ab(arbitration_b=other, seed=seed)
        else:
            info = self.runtime.open_ab(level_off=int(choice.split()[1]), seed=seed)
        self._read_now = True
        return info

    def open_branch(self) -> dict[str, Any]:
        info = self.runtime.open_branch_ab(str(self.branch.value))
        self._read_now = True
        return info

    def close(self) -> None:
        self.runtime.close_ab()
        self._read_now = True

    def go_to_first(self) -> None:
        info = self.runtime.ab()
        first = None if info is None else info["first_command_difference"]
        if first is not None:
            self.timeline.show(first["recorded_tick"])

    # --- frames (the UI's one writer thread) ------------------------------------------------------

    def draw(self, snap: Snapshot, positions: np.ndarray, index: dict[str, int]) -> None:
        """B's ghost at the tick shown, the report when it changed, the diff when the networks did."""
        self._frame += 1
        if self._frame % REPORT_EVERY == 1 or self._read_now:
            self._read_now = False
            self._info = self.runtime.ab()
        info = self._info
        key = None if info is None else (info["serial"], str(info["first_command_difference"]),
                                         str(info["first_pose_difference"]), info["b_last_tick"] // 20)
        if key != self._shown:
            self._shown = key
            self.report.content = report_markdown(info)
            self.first_button.disabled = info is None or info["first_command_difference"] is None
            self.close_button.disabled = info is None
        if self._frame % REPORT_EVERY == 1:
            self._draw_branches()
        self._draw_diff(info, snap, positions, index)
        self._draw_ghost(snap, info)

    def _draw_branches(self) -> None:
        branches = self.runtime.branch_list()
        names = tuple(b["name"] for b in branches)
        if names != self._branches:
            self._branches = names
            self.tree.content = branches_markdown(branches)
            self.branch.options = names or ("(none yet)",)
            self.branch_button.disabled = not names

    def _draw_diff(self, info, snap: Snapshot, positions: np.ndarray, index: dict[str, int]) -> None:
        key = None if info is None else (info["serial"], str(info["diff"]), id(snap.network), len(positions))
        if key == self._drawn_diff:
            return
        self._drawn_diff = key
        if info is None or len(positions) != len(snap.unit_ids):
            self._diff.points = _HIDDEN
            return
        pts, cols = diff_segments(info["diff"], snap.network, positions, index)
        self._diff.points, self._diff.colors = pts, cols

    def _draw_ghost(self, snap: Snapshot, info) -> None:
        side = self.runtime.ab_side(snap.tick) if info is not None else None
        key = None if side is None else (info["serial"], side.tick)
        if key == self._drawn_tick:
            return
        self._drawn_tick = key
        if side is None:
            self._ghost.position = (0.0, 0.0, -1000.0)
            self._trail.points, self._heading.points = _HIDDEN[0, :1], _HIDDEN
            return
        x, y, a = side.pose
        self._ghost.position, self._ghost.wxyz = (x, y, 0.35), _yaw(a)
        trail = trail_of(side.trail_x, side.trail_y)
        self._trail.points = (np.c_[np.array(trail), np.full(len(trail), 0.02)].astype(np.float32)
                              if len(trail) >= 2 else _HIDDEN[0, :1])
        h = a + math.radians(side.chosen_deg)
        length = 1.5 + 8.0 * max(0.0, side.speed_command)
        self._heading.points = np.array([[[x, y, 0.7], [x + math.cos(h) * length, y + math.sin(h) * length, 0.7]]],
                                        dtype=np.float32)
