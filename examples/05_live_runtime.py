"""Drive the live runtime from Python: play, edit a link while it runs, undo, and travel back in time.

``Runtime`` is what ``finegrain serve`` runs behind the browser: one thread
owns the engine and the world; you send it commands and read immutable
snapshots. ``with Runtime(...) as rt`` starts that thread and stops it at the
end. Edits are typed data (``finegrain.edits``) and every one can be undone;
the recorder keeps every tick, so ``rewind`` goes back to any of them.
"""

import time

import finegrain as fg
from finegrain import edits


def wait_for_tick(rt: fg.Runtime, tick: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while rt.snapshot().tick < tick:
        if time.monotonic() > deadline:
            raise TimeoutError(f"the runtime did not reach tick {tick} in {timeout_s} s")
        time.sleep(0.02)


def main() -> None:
    network = fg.load_network(fg.shipped_network("paper"))
    with fg.Runtime(network, seed=3, playing=False, speed_factor=8.0) as rt:
        rt.play()
        wait_for_tick(rt, 100)
        snap = rt.snapshot()
        print(f"tick {snap.tick}: pose {tuple(round(v, 2) for v in snap.pose)}, chosen turn {snap.chosen_deg:+.0f} deg")

        link = next(lk for lk in network.links if lk.target.startswith("turn_choices."))
        revision = rt.apply(edits.PatchLink(source=link.source, target=link.target, weight=0.1))
        print(f"revision {revision}: {rt.history(1)['undo'][0]['text']}")
        wait_for_tick(rt, 200)
        rt.undo()
        rt.pause()

        tick = rt.rewind(50)
        snap = rt.snapshot()
        print(f"rewound to tick {tick}: time {snap.time_s:.2f} s, pose {tuple(round(v, 2) for v in snap.pose)}")


if __name__ == "__main__":
    main()
