"""Run many seeded episodes on a process pool and compare two arbitrations on the same seeds.

Episodes are independent and seeded, so they can run in any order on any
process and give the same rows. Each worker loads the network itself (the
pool sends only a path, a seed and settings). The paired count at the end is
the honest comparison: on how many seeds each arbitration reached the goal
where the other did not.
"""

from concurrent.futures import ProcessPoolExecutor

import finegrain as fg

SEEDS = range(12)


def one_episode(job: tuple[str, int]) -> tuple[str, int, dict]:
    arbitration, seed = job
    network = fg.load_network(fg.shipped_network("paper"))
    settings = fg.EpisodeSettings(arbitration=arbitration, max_time=120.0)
    env, controller = fg.network_episode(network, settings)
    try:
        return arbitration, seed, fg.run_episode(env, controller, seed=seed)
    finally:
        env.close()


def main() -> None:
    jobs = [(arbitration, seed) for arbitration in ("fusion", "priority") for seed in SEEDS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(one_episode, jobs))
    reached = {(a, s): m["reached_goal"] for a, s, m in rows}
    for arbitration in ("fusion", "priority"):
        ok = sum(reached[arbitration, s] for s in SEEDS)
        collisions = sum(m["collisions"] for a, _, m in rows if a == arbitration)
        print(f"{arbitration:8s} reached {ok}/{len(SEEDS)}, collisions {collisions}")
    fusion_only = [s for s in SEEDS if reached["fusion", s] and not reached["priority", s]]
    priority_only = [s for s in SEEDS if reached["priority", s] and not reached["fusion", s]]
    print(f"only fusion reached on seeds {fusion_only}; only priority on {priority_only}")


if __name__ == "__main__":
    main()
