"""Drive the vehicle with the paper's network for one seeded episode and print its metrics.

``network_episode`` makes the two halves of an episode: the ``VehicleEnv`` (a
pymunk world, the VMT sensor and the planner's gradient field, as a gymnasium
environment) and the ``NetworkController`` that drives it with the network.
``run_episode`` resets the env with the seed, runs until the goal is reached,
the vehicle is stuck or time is up, and returns the metrics. The same seed gives
the same episode, bit for bit; here once with the two-level network under each
arbitration (fusion of votes, and the priority baseline).
"""

from dataclasses import replace

import finegrain as fg


def main() -> None:
    network = fg.load_network(fg.shipped_network("paper"))
    settings = fg.EpisodeSettings(scenario="random", difficulty="default")
    for arbitration in ("fusion", "priority"):
        env, controller = fg.network_episode(network, replace(settings, arbitration=arbitration))
        metrics = fg.run_episode(env, controller, seed=3)
        print(f"{arbitration:8s} end {metrics['end']:8s} reached {metrics['reached_goal']!s:5s} "
              f"in {metrics['time_s']:6.1f} s, path {metrics['path_length_m']:6.1f} m, "
              f"collisions {metrics['collisions']}")
        env.close()


if __name__ == "__main__":
    main()
