"""The networks of Rosenblatt and Payton (1989), built with the builder API.

- level 1 (Figures 8-13): LENGTH and OBSTACLE inputs from the Vehicle Model
  Trajectory, TRAJECTORY SELECTION (SAFE TRAJECTORY, UNSAFE LEFT/RIGHT
  NEIGHBOR, SAFE PATH), command fusion in TURN CHOICES (latched: it updates
  only on new LENGTH or OBSTACLE input), CHOSEN TURN by winner-take-all,
  TRAJECTORY SPEED (CHOSEN SAFE PATH, its VALUE, SPEED) and ADJUST SPEED
  (MOVEMENT);
- level 2 (Figures 14-16): PURSUE GOAL (GRADIENT FIELD inputs, FOLLOW
  GRADIENT), fused into the same TURN CHOICES without touching level 1;
- the compromise of Figures 4 and 7: two behaviors' preferences over A-E.

Headings: K units per place-coded group, headings increasing with the index,
positive to the vehicle's left, so unit k's left neighbor is k + 1. Every
number is a field of ``PaperWeights``; ``networks/README.md`` says why each
is what it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from finegrain.model import Network, merge_fragment_data, validate_network

from .builder import NetworkBuilder, Side

LENGTH, OBSTACLE, MOVEMENT, GRADIENT, PROGRESS = "length", "obstacle", "movement", "gradient", "progress"
LEVEL1_BEHAVIORS = ("trajectory_selection", "trajectory_speed", "adjust_speed")


@dataclass(frozen=True)
class PaperWeights:
    length: float = 1.0  # LENGTH -> SAFE TRAJECTORY straight ahead: the safe share of the sensor range
    length_edge: float = 0.95  # ... and at the edge of the fan: equally clear headings favor turning less
    obstacle: float = -0.3  # OBSTACLE -> SAFE TRAJECTORY: a trajectory ending at an obstacle costs 0.3 of the range
    movement: float = -1.0  # MOVEMENT -> SAFE TRAJECTORY: distance travelled is no longer ahead
    neighbor_self: float = 1.0  # SAFE TRAJECTORY k -> UNSAFE ... NEIGHBOR k
    neighbor_other: float = -1.0  # SAFE TRAJECTORY of the neighbor -> UNSAFE ... NEIGHBOR k
    # UNSAFE ... NEIGHBOR's output saturates at this hazard: two blocked neighbors of a clear heading
    # cost it 2 x 0.5 x 0.6 = 0.6 and leave a SAFE PATH of 0.4 (uncapped, 0.5 + 0.5 cancelled it).
    neighbor_cap: float = 0.6
    neighbor_penalty: float = -0.5  # UNSAFE ... NEIGHBOR -> SAFE PATH, each side
    safe_path: float = 1.0  # SAFE TRAJECTORY -> SAFE PATH
    # SAFE PATH at or below this is no way: UNSAFE PATH vetoes the heading in TURN CHOICES and SPEED is 0.
    unsafe_at: float = 0.05
    unsafe_veto: float = -1.0  # UNSAFE PATH -> TURN CHOICES: below any heading that is not vetoed
    no_way: float = -1.0  # NO SAFE PATH -> TURN CHOICES of every heading but the two hard turns: turn round
    # NO SAFE PATH -> TURN CHOICES of the two hard turns: lifts them out of the veto (-1 - 1 clips), so that
    # they compete on SAFE PATH and the goal as usual.
    no_way_edges: float = 1.0
    # UNSAFE PATH straight ahead -> TURN CHOICES of the right half: pass an obstacle dead ahead on the right
    # when there is no memory of a turn (PASS RIGHT; PASS LEFT below). Less than 0.6 x 0.05 - 0.4 - (0.6 x
    # 0.05 + 0.4 - 1) = 0.2: a vetoed heading still loses to any other; 0.19, as near that bound as it goes,
    # so that the memory holds against a slightly better other side (0.15 let level 1 turn to and fro on
    # seed 153 of the tuning set).
    pass_right: float = 0.19
    # PASS LEFT instead of PASS RIGHT while the last choice was a left turn (LAST SIDE +1): the vehicle keeps
    # turning in place the way it turned, instead of to and fro between two headings (level 1 froze that way
    # on seeds 70, 71, 89). The same 0.19 to the left half: the bound above holds on either side.
    pass_left: float = 0.19
    fuse_trajectory: float = 0.6  # SAFE PATH -> TURN CHOICES
    fuse_goal: float = 0.4  # FOLLOW GRADIENT -> TURN CHOICES (the two sum to 1: TURN CHOICES never clips)
    # SAFE TRAJECTORY's output: as its activation when safe, and -1 (a veto) for a trajectory
    # blocked close by (activation -0.3 or less: an obstacle within 30 % of the range).
    safe_points: tuple[tuple[float, float], ...] = ((-1.0, -1.0), (-0.05, -1.0), (0.05, 0.05), (1.0, 1.0))
    # SAFE SPEED as a function of CHOSEN SAFE PATH VALUE: 0 up to ``unsafe_at``, then at once a creep
    # (0.15 of the maximum speed: no speed that tends to 0 while the path is safe), full speed from 0.6.
    speed_points: tuple[tuple[float, float], ...] = ((-1.0, 0.0), (0.05, 0.0), (0.0501, 0.15), (0.6, 1.0),
                                                     (1.0, 1.0))
    # TURN SPEED: the speed allowed for the chosen turn, 1 straight ahead, falling by ``turn_slow`` per
    # 10 degrees of turn, never below ``turn_floor`` (the vehicle still moves while it turns hard).
    turn_slow: float = 0.15
    turn_floor: float = 0.1
    # AHEAD SPEED as a function of SAFE TRAJECTORY straight ahead: the vehicle moves along its present
    # heading while it turns, so it does not move forward into an obstacle close ahead (vetoed: -1).
    ahead_points: tuple[tuple[float, float], ...] = ((-1.0, 0.0), (0.0, 0.0), (0.02, 0.1), (0.25, 1.0), (1.0, 1.0))
    # FOLLOW GRADIENT as a function of the agreement cos(divergence): flat near agreement,
    # steeper as the divergence grows (see networks/README.md).
    follow_points: tuple[tuple[float, float], ...] = ((-1.0, -1.0), (0.0, -0.5), (0.5, 0.2), (0.866, 0.8), (1.0, 1.0))

    def turn_speed(self, heading_deg: float) -> float:
        """CHOSEN TURN k -> TURN SPEED: the speed allowed while turning ``heading_deg``."""
        return round(max(self.turn_floor, 1.0 - self.turn_slow * abs(heading_deg) / 10.0), 6)


def headings(k: int = 15, span_deg: float = 70.0) -> list[float]:
    """K headings from -span to +span degrees, evenly spaced (integers where they are whole)."""
    if k < 2:
        raise ValueError("a place-coded group needs at least 2 headings")
    out = [-span_deg + 2 * span_deg * i / (k - 1) for i in range(k)]
    return [int(h) if float(h).is_integer() else round(h, 6) for h in out]


# Layout (layout units; the UI draws a row per y, its label at its left): every place-coded row has a y of its own,
# a unit apart (a circle is 0.9 across), from GRADIENT FIELD at -1.5 up to CHOSEN SAFE PATH at 12: SAFE PATH 5,
# UNSAFE PATH 6, FOLLOW GRADIENT 7, ESCAPE PATH 8 and ESCAPE GOAL 9 (level 3's rows kept free in the others), TURN
# CHOICES 10. The single units above: CHOSEN SAFE PATH VALUE 13, the three speed limits in row 14 six apart (the
# second and third have their labels above them) and SPEED at 16, clear of those labels. Single units that share
# a row with others have their labels above them: they are two rows apart (ESCAPE's column) or off the rows' ends.
def _row(hs: list[float], y: float) -> list[list[float]]:
    """Layout positions of a place-coded row: the first heading (the rightmost turn, -span) on the right, so that
    left turns (positive headings) are drawn on the left, as users read them."""
    return [[float((len(hs) - 1) / 2 - i), y] for i in range(len(hs))]


def _labels(hs: list[float]) -> list[str]:
    return [f"{h:+g} deg" if h else "0 deg" for h in hs]


def _arbitration_meta(hs: list[float]) -> dict[str, Any]:
    return {"headings_deg": hs, "arbitration": {"fusion_group": "turn_choices", "choice_group": "chosen_turn"}}


def level1_builder(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights()) -> NetworkBuilder:
    """The first level of competence: avoid obstacles while wandering."""
    hs = headings(k, span_deg)
    b = NetworkBuilder(
        name="paper-level1",
        description="Rosenblatt & Payton 1989, first level of competence: TRAJECTORY SELECTION, "
                    "TRAJECTORY SPEED and ADJUST SPEED over VMT input (Figures 8-13).",
        meta=_arbitration_meta(hs),
    )
    # Under priority arbitration, obstacle avoidance inhibits the others when the trajectory
    # straight ahead is unsafe (the subsumption design of the paper's earlier system).
    b.behavior("trajectory_selection", 1, label="TRAJECTORY SELECTION",
               meta={"priority": {"rank": 2, "active": {"when": "center_below", "threshold": 0.03}}})
    b.behavior("trajectory_speed", 1, label="TRAJECTORY SPEED")
    b.behavior("adjust_speed", 1, label="ADJUST SPEED")
    units = _level1_units(b, hs, w)
    _level1_links(b, hs, w, **units)
    return b


def _level1_units(b: NetworkBuilder, hs: list[float], w: PaperWeights) -> dict[str, Any]:
    """Level 1's units, in the order of the shipped files, by name (and the first link: LAST SIDE's clock)."""
    k, lab = len(hs), _labels(hs)
    length = b.place_coded("length", k, kind="input", tag=LENGTH, group_label="LENGTH", labels=lab,
                           positions=_row(hs, 0.0))
    obstacle = b.place_coded("obstacle", k, kind="input", tag=OBSTACLE, group_label="OBSTACLE", labels=lab,
                             positions=_row(hs, 1.0))
    movement = b.single("movement", kind="input", tag=MOVEMENT, group_label="MOVEMENT", behavior="adjust_speed",
                        position=[float(k) / 2 + 1.5, 2.0])
    safe_traj = b.place_coded("safe_trajectory", k, group_label="SAFE TRAJECTORY", behavior="trajectory_selection",
                              output={"fn": "piecewise", "points": [list(p) for p in w.safe_points]},
                              labels=lab, positions=_row(hs, 2.0))
    cap = {"fn": "piecewise", "points": [[-1.0, 0.0], [0.0, 0.0], [w.neighbor_cap, w.neighbor_cap],
                                         [1.0, w.neighbor_cap]]}
    left = b.place_coded("unsafe_left_neighbor", k, group_label="UNSAFE LEFT NEIGHBOR",
                         behavior="trajectory_selection", output=cap, labels=lab, positions=_row(hs, 3.0))
    right = b.place_coded("unsafe_right_neighbor", k, group_label="UNSAFE RIGHT NEIGHBOR",
                          behavior="trajectory_selection", output=cap, labels=lab, positions=_row(hs, 4.0))
    safe_path = b.place_coded("safe_path", k, group_label="SAFE PATH", behavior="trajectory_selection", labels=lab,
                              positions=_row(hs, 5.0))
    # UNSAFE PATH k is 1 when SAFE PATH k is at most ``unsafe_at`` (its activation is -SAFE PATH).
    unsafe = b.place_coded("unsafe_path", k, group_label="UNSAFE PATH", behavior="trajectory_selection",
                           output={"fn": "threshold", "theta": -w.unsafe_at, "high": 1.0, "low": 0.0}, labels=lab,
                           positions=_row(hs, 6.0))
    # NO SAFE PATH is 1 when every heading is unsafe (the least of the UNSAFE PATH outputs).
    no_way = b.single("no_safe_path", group_label="NO SAFE PATH", behavior="trajectory_selection",
                      activation="min", position=[float(k) / 2 + 2.0, 6.0])
    # The side of the turn in force (+1 left, -1 right, 0 straight), and LAST SIDE, that side as it was when
    # the VMT arrived: gated on LENGTH through a direct link from the first LENGTH unit, it updates once per
    # VMT, at the first step, before TURN CHOICES revises, and holds the previous choice's side.
    turn_side = b.single("turn_side", group_label="TURN SIDE", behavior="trajectory_selection",
                         position=[float(k) / 2 + 2.0, 10.0])
    last_side = b.single("last_side", group_label="LAST SIDE", behavior="trajectory_selection",
                         update_on=[LENGTH], position=[float(k) / 2 + 2.0, 9.0])
    # Its clock (the tag, not the value), the first link of the network: the search for back links takes it
    # first, so the one back link of the loop CHOSEN TURN -> TURN SIDE -> LAST SIDE -> PASS ... -> TURN
    # CHOICES -> CHOSEN TURN is TURN SIDE -> LAST SIDE, the memory itself, and every other link stays forward.
    b.link(length[0], last_side, 0.0)
    relu = {"fn": "piecewise", "points": [[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0]]}
    # PASS LEFT: an obstacle dead ahead while the last turn was to the left; PASS RIGHT: one dead ahead
    # otherwise (the last turn was to the right, or none).
    pass_left = b.single("pass_left", group_label="PASS LEFT", behavior="trajectory_selection",
                         activation="product", output=relu, position=[float(k) / 2 + 2.0, 7.0])
    pass_right = b.single("pass_right", group_label="PASS RIGHT", behavior="trajectory_selection", output=relu,
                          position=[float(k) / 2 + 2.0, 8.0])
    turn = b.place_coded("turn_choices", k, group_label="TURN CHOICES", update_on=[LENGTH, OBSTACLE], labels=lab,
                         positions=_row(hs, 10.0))
    chosen = b.place_coded("chosen_turn", k, group_label="CHOSEN TURN", activation="wta", labels=lab,
                           positions=_row(hs, 11.0))
    csp = b.place_coded("chosen_safe_path", k, group_label="CHOSEN SAFE PATH", behavior="trajectory_speed",
                        activation="product", labels=lab, positions=_row(hs, 12.0))
    value = b.single("chosen_safe_path_value", group_label="CHOSEN SAFE PATH VALUE", behavior="trajectory_speed",
                     position=[0.0, 13.0])
    safe_speed = b.single("safe_speed", group_label="SAFE SPEED", behavior="trajectory_speed",
                          output={"fn": "piecewise", "points": [list(p) for p in w.speed_points]},
                          position=[-6.0, 14.0])
    turn_speed = b.single("turn_speed", group_label="TURN SPEED", behavior="trajectory_speed",
                          position=[0.0, 14.0])
    ahead_speed = b.single("ahead_speed", group_label="AHEAD SPEED", behavior="trajectory_speed",
                           activation="min", output={"fn": "piecewise", "points": [list(p) for p in w.ahead_points]},
                           position=[6.0, 14.0])
    speed = b.single("speed", group_label="SPEED", behavior="trajectory_speed", activation="min",
                     position=[0.0, 16.0])
    return {"length": length, "obstacle": obstacle, "movement": movement, "safe_traj": safe_traj, "left": left,
            "right": right, "safe_path": safe_path, "unsafe": unsafe, "no_way": no_way, "turn_side": turn_side,
            "last_side": last_side, "pass_left": pass_left, "pass_right": pass_right, "turn": turn,
            "chosen": chosen, "csp": csp, "value": value, "safe_speed": safe_speed, "turn_speed": turn_speed,
            "ahead_speed": ahead_speed, "speed": speed}


def _level1_links(b: NetworkBuilder, hs: list[float], w: PaperWeights, *, length, obstacle, movement, safe_traj,
                  left, right, safe_path, unsafe, no_way, turn_side, last_side, pass_left, pass_right, turn, chosen,
                  csp, value, safe_speed, turn_speed, ahead_speed, speed) -> None:
    """Level 1's links after the first (``_level1_units``), in the order of the shipped files."""
    k = len(hs)
    nearest = min(abs(h) for h in hs)  # straight ahead (both middle headings of an even fan)
    # Figure 9: SAFE TRAJECTORY rises with LENGTH and falls with OBSTACLE.
    span = max(abs(h) for h in hs) or 1.0
    for i, h in enumerate(hs):  # not k: the fan's size is used below
        b.link(length[i], safe_traj[i], round(w.length - (w.length - w.length_edge) * abs(h) / span, 6))
    b.one_to_one(obstacle, safe_traj, w.obstacle)
    # Figure 13: MOVEMENT lowers every SAFE TRAJECTORY.
    b.one_to_all(movement, safe_traj, w.movement)
    # Figure 10: a neighbor more hazardous than this heading activates UNSAFE ... NEIGHBOR
    # (relu of this heading's SAFE TRAJECTORY minus the neighbor's); edge headings have none.
    sides: tuple[tuple[Side, list[str]], ...] = (("left", left), ("right", right))
    for side, group in sides:
        off = 1 if side == "left" else -1
        for i in range(k):
            if 0 <= i + off < k:
                b.link(safe_traj[i], group[i], w.neighbor_self)
        b.from_neighbor(safe_traj, group, side, w.neighbor_other)
    b.one_to_one(safe_traj, safe_path, w.safe_path)
    # An edge heading has one neighbor; the one beyond the fan is unseen and counts as hazardous as
    # the seen one (else a lone clear ray at the edge looked safer than the same ray inside the fan).
    for i in range(k):
        for group, off in ((left, 1), (right, -1)):
            if 0 <= i + off < k:
                edge = not 0 <= i - off < k
                b.link(group[i], safe_path[i], 2 * w.neighbor_penalty if edge else w.neighbor_penalty)
    # Ruling out: a heading with no safe path loses to every heading that has one; with none, every
    # heading but the two hard turns is ruled out too, and the vehicle turns round in place toward the
    # less bad of the two (so it keeps turning the way it began: the side it turns to opens up).
    b.one_to_one(safe_path, unsafe, -1.0)
    b.all_to_one(unsafe, no_way, 1.0)
    # Command fusion and the choice (Figure 11).
    b.one_to_one(safe_path, turn, w.fuse_trajectory)
    b.one_to_one(unsafe, turn, w.unsafe_veto)
    b.one_to_all(no_way, turn[1:-1], w.no_way)
    b.one_to_all(no_way, [turn[0], turn[-1]], w.no_way_edges)
    # An obstacle dead ahead is passed on the side last turned to, else on the right (a fixed side when
    # there is no memory, so that the choice does not swing as the vehicle turns in front of it).
    ahead_unsafe = [u for u, h in zip(unsafe, hs, strict=True) if abs(h) == nearest]
    b.link(last_side, pass_left, 1.0)
    for u in ahead_unsafe:
        b.link(u, pass_left, 1.0)
        b.link(u, pass_right, 1.0)
    b.link(pass_left, pass_right, -1.0)
    b.one_to_all(pass_right, [t for t, hh in zip(turn, hs, strict=True) if hh < 0], w.pass_right)
    b.one_to_all(pass_left, [t for t, hh in zip(turn, hs, strict=True) if hh > 0], w.pass_left)
    b.one_to_one(turn, chosen, 1.0)
    for c, h in zip(chosen, hs, strict=True):
        if h:
            b.link(c, turn_side, 1.0 if h > 0 else -1.0)
    b.link(turn_side, last_side, 1.0)
    # Figure 12: the chosen SAFE PATH sets the speed; the chosen turn caps it (a sharp turn is slow).
    b.one_to_one(safe_path, csp, 1.0)
    b.one_to_one(chosen, csp, 1.0)
    b.all_to_one(csp, value, 1.0)
    b.link(value, safe_speed, 1.0)
    for c, h in zip(chosen, hs, strict=True):
        b.link(c, turn_speed, w.turn_speed(h))
    for st_k, h in zip(safe_traj, hs, strict=True):
        if abs(h) == nearest:
            b.link(st_k, ahead_speed, 1.0)
    for limit in (safe_speed, turn_speed, ahead_speed):
        b.link(limit, speed, 1.0)


def pursue_goal_fragment(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights()) -> dict[str, Any]:
    """PURSUE GOAL (Figure 15) as a fragment to merge into a network that has TURN CHOICES."""
    hs = headings(k, span_deg)
    lab = _labels(hs)
    b = NetworkBuilder()
    b.behavior("pursue_goal", 2, label="PURSUE GOAL",
               meta={"priority": {"rank": 1, "active": {"when": "best_above", "threshold": 0.0}}})
    grad = b.place_coded("gradient_field", k, kind="input", tag=GRADIENT, group_label="GRADIENT FIELD",
                         behavior="pursue_goal", labels=lab, positions=_row(hs, -1.5))
    follow = b.place_coded("follow_gradient", k, group_label="FOLLOW GRADIENT", behavior="pursue_goal",
                           output={"fn": "piecewise", "points": [list(p) for p in w.follow_points]}, labels=lab,
                           positions=_row(hs, 7.0))
    b.one_to_one(grad, follow, 1.0)
    b.one_to_one(follow, [f"turn_choices.{i}" for i in range(k)], w.fuse_goal)
    return {"format": "finegrain.fragment", "version": 1, "name": "pursue_goal",
            "description": "PURSUE GOAL (level 2): follow the gradient field, fused into TURN CHOICES.",
            "behaviors": b.behaviors, "groups": b.groups, "units": b.units, "links": b.links,
            "meta": {"headings_deg": hs}}


@dataclass(frozen=True)
class EscapeWeights:
    """ESCAPE (level 3): every number of its units and links (networks/README.md says why)."""

    # NO PROGRESS as a function of PROGRESS: 1 standing still or going away, 0 from 0.4 of full speed
    # straight down the route (a vehicle slowed for turns round a rock still progresses).
    no_progress_points: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (0.0, 1.0), (0.4, 0.0), (1.0, 0.0))
    stall_keep: float = 0.9  # STALL -> STALL: a leaky integrator, a tenth forgotten per VMT
    stall_gain: float = 0.12  # NO PROGRESS -> STALL: at 1 it reaches 0.7 in 8 VMTs (4 s) from 0
    stall_relief: float = -0.12  # ESCAPE -> STALL: escaping drains it, however it goes, so escape ends
    latch_in: float = 1.0  # STALL -> ESCAPE
    latch_keep: float = 0.5  # ESCAPE -> ESCAPE: on at STALL 0.7, off below 0.2 (hysteresis)
    latch_at: float = 0.7
    cancel_goal: float = -0.4  # ESCAPE x FOLLOW GRADIENT -> TURN CHOICES: undoes PURSUE GOAL's 0.4 vote
    open_space: float = 0.1  # ESCAPE x SAFE PATH -> TURN CHOICES: open space counts 0.7 instead of 0.6
    # ESCAPE LEFT / RIGHT -> TURN CHOICES of that half: commit to the side level 1 last turned to (round, or
    # along the obstacle on the other side), the side level 1 passes an obstacle dead ahead on too: a fixed
    # side fought level 1's and the vehicle turned to and fro in place. 0.7 + 0.25 < 1: TURN CHOICES does
    # not clip; a vetoed heading on that side stays below any safe one.
    side: float = 0.25


def escape_fragment(k: int = 15, span_deg: float = 70.0, w: EscapeWeights = EscapeWeights()) -> dict[str, Any]:
    """ESCAPE (level 3) as a fragment to merge into a network with SAFE PATH, PURSUE GOAL and TURN CHOICES.

    PROGRESS (the fall of the planner's cost-to-go per VMT) feeds a STALL integrator; a latch with
    hysteresis, ESCAPE, engages when STALL is high and then, through product units, cancels PURSUE
    GOAL's votes, adds weight to open space and favors the half of the side level 1 last turned to (LAST
    SIDE: it keeps turning that way, or follows the obstacle on the other side), while it drains STALL so
    that it releases and the goal is tried again.
    """
    hs = headings(k, span_deg)
    lab = _labels(hs)
    b = NetworkBuilder()
    b.behavior("escape", 3, label="ESCAPE",
               meta={"priority": {"rank": 3, "active": {"when": "best_above", "threshold": 0.0}}})
    x = float(k) / 2 + 8.5  # right of MOVEMENT and level 1's NO SAFE PATH, PASS and SIDE units: clear of their labels
    progress = b.single("progress", kind="input", tag=PROGRESS, group_label="PROGRESS", behavior="escape",
                        position=[x, -1.5])
    no_progress = b.single("no_progress", group_label="NO PROGRESS", behavior="escape",
                           output={"fn": "piecewise", "points": [list(p) for p in w.no_progress_points]},
                           position=[x, 1.0])
    clip01 = {"fn": "piecewise", "points": [[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0]]}
    stall = b.single("stall", group_label="STALL", behavior="escape", output=clip01, update_on=[PROGRESS],
                     position=[x, 3.0])
    escape = b.single("escape", group_label="ESCAPE", behavior="escape", update_on=[PROGRESS],
                      output={"fn": "threshold", "theta": w.latch_at, "high": 1.0, "low": 0.0}, position=[x, 5.0])
    goal = b.place_coded("escape_goal", k, group_label="ESCAPE GOAL", behavior="escape", activation="product",
                         labels=lab, positions=_row(hs, 9.0))
    open_ = b.place_coded("escape_path", k, group_label="ESCAPE PATH", behavior="escape", activation="product",
                          labels=lab, positions=_row(hs, 8.0))
    b.link(progress, no_progress, 1.0)
    b.link(no_progress, stall, w.stall_gain)
    b.link(stall, stall, w.stall_keep)
    b.link(escape, stall, w.stall_relief)
    b.link(stall, escape, w.latch_in)
    b.link(escape, escape, w.latch_keep)
    turn = [f"turn_choices.{i}" for i in range(k)]
    b.one_to_all(escape, goal, 1.0)
    b.one_to_one([f"follow_gradient.{i}" for i in range(k)], goal, 1.0)
    b.one_to_all(escape, open_, 1.0)
    b.one_to_one([f"safe_path.{i}" for i in range(k)], open_, 1.0)
    b.one_to_one(goal, turn, w.cancel_goal)
    b.one_to_one(open_, turn, w.open_space)
    # The side it commits to is level 1's LAST SIDE: left after a left turn, else right (ESCAPE LEFT, and
    # ESCAPE RIGHT = ESCAPE - ESCAPE LEFT), so that ESCAPE and level 1's pass side never pull apart.
    relu = {"fn": "piecewise", "points": [[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0]]}
    go_left = b.single("escape_left", group_label="ESCAPE LEFT", behavior="escape", activation="product",
                       output=relu, position=[x, 7.0])
    go_right = b.single("escape_right", group_label="ESCAPE RIGHT", behavior="escape", output=relu,
                        position=[x, 9.0])
    b.link(escape, go_left, 1.0)
    b.link("last_side", go_left, 1.0)
    b.link(escape, go_right, 1.0)
    b.link(go_left, go_right, -1.0)
    b.one_to_all(go_left, [t for t, h in zip(turn, hs, strict=True) if h > 0], w.side)
    b.one_to_all(go_right, [t for t, h in zip(turn, hs, strict=True) if h < 0], w.side)
    return {"format": "finegrain.fragment", "version": 1, "name": "escape",
            "description": "ESCAPE (level 3): when PROGRESS toward the goal stalls, a latch cancels PURSUE "
                           "GOAL's votes and follows open space on the side it last turned to until the stall drains.",
            "behaviors": b.behaviors, "groups": b.groups, "units": b.units, "links": b.links,
            "meta": {"headings_deg": hs}}


def paper_level3_data(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights(),
                      e: EscapeWeights = EscapeWeights()) -> dict[str, Any]:
    """All three levels: paper.json's units and links exactly as they are, with ESCAPE added."""
    out = merge_fragment_data(paper_network_data(k, span_deg, w), escape_fragment(k, span_deg, e))
    out["name"] = "paper-level3"
    out["description"] = ("Rosenblatt & Payton 1989, levels 1 and 2, and a third level of competence built "
                          "the same way: ESCAPE, out of cul-de-sacs and away from what the planner missed.")
    return out


def paper_level3(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights(),
                 e: EscapeWeights = EscapeWeights()) -> Network:
    return validate_network(paper_level3_data(k, span_deg, w, e))


def paper_network_data(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights()) -> dict[str, Any]:
    """Level 1 plus PURSUE GOAL: level 1's units and links exactly as they are, with level 2 added."""
    base = level1_builder(k, span_deg, w).data()
    out = merge_fragment_data(base, pursue_goal_fragment(k, span_deg, w))
    out["name"] = "paper"
    out["description"] = ("Rosenblatt & Payton 1989, both levels of competence: level 1 plus PURSUE GOAL, "
                          "fused in TURN CHOICES (Figures 8-16).")
    return out


def paper_level1(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights()) -> Network:
    return level1_builder(k, span_deg, w).build()


def paper(k: int = 15, span_deg: float = 70.0, w: PaperWeights = PaperWeights()) -> Network:
    return validate_network(paper_network_data(k, span_deg, w))


COMPROMISE_CHOICES = ("A", "B", "C", "D", "E")


def compromise(priority_1: float = 0.6, priority_2: float = 0.4) -> Network:
    """Figures 4, 5 and 7: two behaviors' preferences over the choices A-E, fused or arbitrated.

    Behavior 1 has the higher priority (it may inhibit behavior 2, Figure 5);
    under fusion its links carry the larger weight.
    """
    b = NetworkBuilder(
        name="compromise",
        description="Figures 4, 5 and 7: two behaviors vote over A-E; fusion finds the compromise E, "
                    "priority arbitration gives A or D.",
        meta={"choices": list(COMPROMISE_CHOICES),
              "arbitration": {"fusion_group": "command", "choice_group": "chosen"}},
    )
    b.behavior("behavior_1", 2, label="BEHAVIOR 1",
               meta={"priority": {"rank": 2, "active": {"when": "best_above", "threshold": 0.0}}})
    b.behavior("behavior_2", 1, label="BEHAVIOR 2",
               meta={"priority": {"rank": 1, "active": {"when": "best_above", "threshold": 0.0}}})
    row = [[float(i - 2), 0.0] for i in range(5)]
    ids = {}
    for g, label, y in (("behavior_1", "BEHAVIOR 1", 0.0), ("behavior_2", "BEHAVIOR 2", 1.0)):
        b.group(g, label=label, behavior=g)
        ids[g] = [b.input(f"{g}.{c}", group=g, tag=g, label=c, position=[p[0], y])
                  for c, p in zip(COMPROMISE_CHOICES, row, strict=True)]
    b.group("command", label="COMMAND")
    b.group("chosen", label="CHOSEN")
    command = [b.unit(f"command.{c}", group="command", label=c, position=[p[0], 3.0])
               for c, p in zip(COMPROMISE_CHOICES, row, strict=True)]
    chosen = [b.unit(f"chosen.{c}", group="chosen", activation="wta", label=c, position=[p[0], 4.0])
              for c, p in zip(COMPROMISE_CHOICES, row, strict=True)]
    b.one_to_one(ids["behavior_1"], command, priority_1)
    b.one_to_one(ids["behavior_2"], command, priority_2)
    b.one_to_one(command, chosen, 1.0)
    return b.build()

