"""Build a small place-coded network in code and watch selective unit update.

``NetworkBuilder`` writes format-v1 data and validates it once, in ``build()``.
Here: five headings of VMT lengths (inputs, tagged ``vmt``), a SAFE PATH group
that thresholds them, a TURN CHOICES group that sums the votes of SAFE PATH and
of a GOAL input (tagged ``goal``), and a unit that updates only when new VMT
input arrives (``update_on: ["vmt"]``), the paper's latch: a new goal alone does
not change it. The network is then written out as JSON, as the browser exports.
"""

import finegrain as fg


def build() -> fg.Network:
    b = fg.NetworkBuilder(name="five-headings", meta={"headings_deg": [-40, -20, 0, 20, 40]})
    length = b.place_coded("length", 5, kind="input", tag="vmt", group_label="LENGTH")
    goal = b.place_coded("goal", 5, kind="input", tag="goal", group_label="GOAL")
    safe = b.place_coded("safe_path", 5, group_label="SAFE PATH", output={"fn": "threshold", "theta": 0.5})
    choices = b.place_coded("turn_choices", 5, group_label="TURN CHOICES")
    latch = b.single("clear_ahead", group_label="CLEAR AHEAD (latched on vmt)", update_on=["vmt"])
    b.one_to_one(length, safe, 1.0)
    b.one_to_one(safe, choices, 0.6)
    b.one_to_one(goal, choices, 0.4)
    b.link(safe[2], latch, 1.0)
    b.link(goal[2], latch, 1.0)  # read, but a goal's tag does not make the latch update
    return b.build()


def main() -> None:
    network = build()
    engine = fg.Engine(network)

    engine.set_inputs({f"length.{k}": v for k, v in enumerate([0.2, 0.9, 1.0, 0.9, 0.3])})
    engine.settle()
    print("after a VMT: TURN CHOICES", [round(engine.activation(f"turn_choices.{k}"), 2) for k in range(5)],
          "CLEAR AHEAD", round(engine.output("clear_ahead"), 2))

    engine.set_inputs({f"goal.{k}": v for k, v in enumerate([1.0, 0.5, -0.8, -0.5, -1.0])})
    engine.settle()
    print("after a goal: TURN CHOICES", [round(engine.activation(f"turn_choices.{k}"), 2) for k in range(5)],
          "CLEAR AHEAD", round(engine.output("clear_ahead"), 2), "(unchanged: it updates on vmt only)")

    engine.set_inputs({f"length.{k}": v for k, v in enumerate([0.2, 0.9, 1.0, 0.9, 0.3])})
    engine.settle()
    print("the same VMT again: CLEAR AHEAD", round(engine.output("clear_ahead"), 2), "(now it reads the goal too)")

    text = fg.dump_network(network)
    print(f"{len(text)} bytes of format-v1 JSON; parses back equal: {fg.parse_network(text) == network}")


if __name__ == "__main__":
    main()
