"""Load a shipped network, feed its inputs by hand and step it.

Shows the engine alone, without a vehicle: ``load_network`` validates the file,
``Engine`` compiles it to arrays, ``set_inputs`` writes input units (each write
emits the input's tag), ``settle`` steps until no unit changes, and
``activation``/``output`` read units by their ids. Here a clear path straight
ahead and an obstacle close on one side: the TURN CHOICES vote for the straight
path, and the winner-take-all picks one heading: the one unit of CHOSEN TURN that is on.
"""

import finegrain as fg


def main() -> None:
    network = fg.load_network(fg.shipped_network("paper_level1"))
    engine = fg.Engine(network)
    headings = [u.id for u in network.units if u.id.startswith("length.")]
    print(f"{network.name}: {len(network.units)} units, {len(network.links)} links, inputs {headings[:3]}...")

    # VMT lengths in [0, 1]: 1 is a clear 20 m trajectory; the headings -70 to -50 deg are blocked close by.
    ranges = {uid: 1.0 for uid in headings}
    for uid in headings[:3]:
        ranges[uid] = 0.05
    engine.set_inputs(ranges)
    steps = engine.settle()
    print(f"settled in {steps} steps")

    # Place coding: unit i of TURN CHOICES and of CHOSEN TURN stands for heading i of the VMT fan.
    fan = network.meta["headings_deg"]
    for i, heading in enumerate(fan):
        vote, chosen = engine.activation(f"turn_choices.{i}"), engine.output(f"chosen_turn.{i}")
        print(f"  {heading:+4d} deg  TURN CHOICES {vote:+.3f}  {'<- CHOSEN TURN' if chosen > 0 else ''}")


if __name__ == "__main__":
    main()
