"""The vehicle as a gymnasium environment: ``gymnasium.make("finegrain/Vehicle-v0")``.

Importing ``finegrain.sim`` registers the environment, so any gymnasium tool
(wrappers, vector envs, an RL library) can use it. Randomness comes only from
the seed given to ``reset``: the same seed gives the same terrain, the same
observations and the same rewards. Here a random policy, seeded, for a few
hundred steps, and gymnasium's own checker on the env.
"""

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import finegrain as fg
import finegrain.sim  # noqa: F401  (registers finegrain/Vehicle-v0)


def main() -> None:
    settings = fg.EpisodeSettings(difficulty="easy", max_time=20.0)
    env = gymnasium.make("finegrain/Vehicle-v0", settings=settings)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=7)
    env.action_space.seed(7)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total, steps = total + float(reward), steps + 1
        if terminated or truncated:
            break
    print(f"{steps} steps, reward {total:+.2f}, end {info['metrics']['end']}, "
          f"last VMT lengths {np.round(obs['length'][:5], 1)}...")
    env.close()


if __name__ == "__main__":
    main()
