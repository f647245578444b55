"""Write your own policy and compare it with the network on the same seeds.

A policy is any object with ``act(obs) -> action`` (and, if it likes,
``reset()`` at the start of an episode). The observation is a dict: ``length``
(the VMT's safe distance per heading, m), ``blocked``, ``gradient`` (the
planner's field sampled per heading, in [-1, 1]), ``pose``, ``goal`` and more;
the action is ``[turn, speed]``, turn in [-1, 1] (a fraction of the widest
heading) and speed in [0, 1]. This one is a hand-written "longest free
heading, leaning toward the goal" rule: a monolithic behavior of the kind the
paper argues against, next to the network on the same terrain.
"""

import numpy as np

import finegrain as fg


class LongestFreeHeading:
    """Turn toward the heading with the most free distance, weighted by the gradient field; slow when blocked."""

    def __init__(self, env: fg.VehicleEnv):
        self.fan = np.asarray(env.headings_deg)
        self.range_m = env.settings.sensor_range

    def act(self, obs: dict) -> np.ndarray:
        free = obs["length"] / self.range_m
        score = free + 0.5 * obs["gradient"]
        best = int(np.argmax(score))
        turn = self.fan[best] / np.abs(self.fan).max()
        speed = 0.3 + 0.7 * free[best]
        return np.array([turn, speed])


def main() -> None:
    network = fg.load_network(fg.shipped_network("paper"))
    settings = fg.EpisodeSettings(max_time=120.0)
    for seed in range(3):
        env, controller = fg.network_episode(network, settings)
        ours = fg.run_episode(env, LongestFreeHeading(env), seed=seed)
        theirs = fg.run_episode(env, controller, seed=seed)
        print(f"seed {seed}: hand-written {ours['end']:8s} {ours['time_s']:6.1f} s {ours['collisions']} collisions"
              f" | network {theirs['end']:8s} {theirs['time_s']:6.1f} s {theirs['collisions']} collisions")
        env.close()


if __name__ == "__main__":
    main()
