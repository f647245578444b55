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

from app.model import Network, merge_fragment_data, validate_network

from .builder import NetworkBuilder, Side

LENGTH, OBSTACLE, MOVEMENT, GRADIENT = "length", "obstacle", "movement", "gradient"
LEVEL1_BEHAVIORS = ("trajectory_selection", "trajectory_speed", "adjust_speed")


@dataclass(frozen=True)
class PaperWeights:
    length: float = 1.0  # LENGTH -> SAFE TRAJECTORY straight ahead: the safe share of the sensor range
    length_edge: float = 0.95  # ... and at the edge of the fan: equally clear headings favor turning less
    obstacle: float = -0.3  # OBSTACLE -> SAFE TRAJECTORY: a trajectory ending at an obstacle costs 0.3 of the range
    movement: float = -1.0  # MOVEMENT -> SAFE TRAJECTORY: distance travelled is no longer ahead
    neighbor_self: float = 1.0  # SAFE TRAJECTORY k -> UNSAFE ... NEIGHBOR k
    neighbor_other: float = -1.0  # SAFE TRAJECTORY of the neighbor -> UNSAFE ... NEIGHBOR k
    neighbor_penalty: float = -0.5  # UNSAFE ... NEIGHBOR -> SAFE PATH, each side
    safe_path: float = 1.0  # SAFE TRAJECTORY -> SAFE PATH
    fuse_trajectory: float = 0.6  # SAFE PATH -> TURN CHOICES
    fuse_goal: float = 0.4  # FOLLOW GRADIENT -> TURN CHOICES (the two sum to 1: TURN CHOICES never clips)
    # SAFE TRAJECTORY's output: as its activation when safe, and -1 (a veto) for a trajectory
    # blocked close by (activation -0.3 or less: an obstacle within 30 % of the range).
    safe_points: tuple[tuple[float, float], ...] = ((-1.0, -1.0), (-0.05, -1.0), (0.05, 0.05), (1.0, 1.0))
    # SPEED as a function of CHOSEN SAFE PATH VALUE: stop below 0.05, full speed from 0.6.
    speed_points: tuple[tuple[float, float], ...] = ((-1.0, 0.0), (0.0, 0.0), (0.02, 0.15), (0.6, 1.0), (1.0, 1.0))
    # FOLLOW GRADIENT as a function of the agreement cos(divergence): flat near agreement,
    # steeper as the divergence grows (see networks/README.md).
    follow_points: tuple[tuple[float, float], ...] = ((-1.0, -1.0), (0.0, -0.5), (0.5, 0.2), (0.866, 0.8), (1.0, 1.0))


def headings(k: int = 15, span_deg: float = 70.0) -> list[float]:
    """K headings from -span to +span degrees, evenly spaced (integers where they are whole)."""
    if k < 2:
        raise ValueError("a place-coded group needs at least 2 headings")
    out = [-span_deg + 2 * span_deg * i / (k - 1) for i in range(k)]
    return [int(h) if float(h).is_integer() else round(h, 6) for h in out]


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
    lab = _labels(hs)
    b = NetworkBuilder(
        name="paper-level1",
        description="Rosenblatt & Payton 1989, first level of competence: TRAJECTORY SELECTION, "
                    "TRAJECTORY SPEED and ADJUST SPEED over VMT input (Figures 8-13).",
        meta=_arbitration_meta(hs),
    )
    # Under priority arbitration, obstacle avoidance inhibits the others when the trajectory
    # straight ahead is unsafe (the subsumption design of the paper's earlier system).
    b.behavior("trajectory_selection", 1, label="TRAJECTORY SELECTION",
               meta={"priority": {"rank": 2, "active": {"when": "center_below", "threshold": 0.1}}})
    b.behavior("trajectory_speed", 1, label="TRAJECTORY SPEED")
    b.behavior("adjust_speed", 1, label="ADJUST SPEED")

    length = b.place_coded("length", k, kind="input", tag=LENGTH, group_label="LENGTH", labels=lab,
                           positions=_row(hs, 0.0))
    obstacle = b.place_coded("obstacle", k, kind="input", tag=OBSTACLE, group_label="OBSTACLE", labels=lab,
                             positions=_row(hs, 1.0))
    movement = b.single("movement", kind="input", tag=MOVEMENT, group_label="MOVEMENT", behavior="adjust_speed",
                        position=[float(k) / 2 + 1.5, 2.0])
    safe_traj = b.place_coded("safe_trajectory", k, group_label="SAFE TRAJECTORY", behavior="trajectory_selection",
                              output={"fn": "piecewise", "points": [list(p) for p in w.safe_points]},
                              labels=lab, positions=_row(hs, 2.0))
    left = b.place_coded("unsafe_left_neighbor", k, group_label="UNSAFE LEFT NEIGHBOR",
                         behavior="trajectory_selection", output={"fn": "relu"}, labels=lab, positions=_row(hs, 3.0))
    right = b.place_coded("unsafe_right_neighbor", k, group_label="UNSAFE RIGHT NEIGHBOR",
                          behavior="trajectory_selection", output={"fn": "relu"}, labels=lab, positions=_row(hs, 4.0))
    safe_path = b.place_coded("safe_path", k, group_label="SAFE PATH", behavior="trajectory_selection", labels=lab,
                              positions=_row(hs, 5.0))
    turn = b.place_coded("turn_choices", k, group_label="TURN CHOICES", update_on=[LENGTH, OBSTACLE], labels=lab,
                         positions=_row(hs, 7.0))
    chosen = b.place_coded("chosen_turn", k, group_label="CHOSEN TURN", activation="wta", labels=lab,
                           positions=_row(hs, 8.0))
    csp = b.place_coded("chosen_safe_path", k, group_label="CHOSEN SAFE PATH", behavior="trajectory_speed",
                        activation="product", labels=lab, positions=_row(hs, 9.0))
    value = b.single("chosen_safe_path_value", group_label="CHOSEN SAFE PATH VALUE", behavior="trajectory_speed",
                     position=[0.0, 10.0])
    speed = b.single("speed", group_label="SPEED", behavior="trajectory_speed",
                     output={"fn": "piecewise", "points": [list(p) for p in w.speed_points]}, position=[0.0, 11.0])

    # Figure 9: SAFE TRAJECTORY rises with LENGTH and falls with OBSTACLE.
    span = max(abs(h) for h in hs) or 1.0
    for k, h in enumerate(hs):
        b.link(length[k], safe_traj[k], round(w.length - (w.length - w.length_edge) * abs(h) / span, 6))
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
    b.one_to_one(left, safe_path, w.neighbor_penalty)
    b.one_to_one(right, safe_path, w.neighbor_penalty)
    # Command fusion and the choice (Figure 11).
    b.one_to_one(safe_path, turn, w.fuse_trajectory)
    b.one_to_one(turn, chosen, 1.0)
    # Figure 12: the chosen SAFE PATH sets the speed.
    b.one_to_one(safe_path, csp, 1.0)
    b.one_to_one(chosen, csp, 1.0)
    b.all_to_one(csp, value, 1.0)
    b.link(value, speed, 1.0)
    return b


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
                           positions=_row(hs, 6.0))
    b.one_to_one(grad, follow, 1.0)
    b.one_to_one(follow, [f"turn_choices.{i}" for i in range(k)], w.fuse_goal)
    return {"format": "finegrain.fragment", "version": 1, "name": "pursue_goal",
            "description": "PURSUE GOAL (level 2): follow the gradient field, fused into TURN CHOICES.",
            "behaviors": b.behaviors, "groups": b.groups, "units": b.units, "links": b.links,
            "meta": {"headings_deg": hs}}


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

