"""Compile numba's kernels before they are needed: the first call of each compiles it (about 20 s on a fresh
install, 2 cores), or loads it from numba's cache (about 1 s). ``serve`` warms them before the live loop starts,
so that the first tick does not hold the runtime's thread; the test suite warms them once before its workers
start, so that they load them from the cache instead of compiling them each at once."""

from __future__ import annotations

import time
from dataclasses import replace

from finegrain.model import load_network
from finegrain.resources import default_network

from .controller import network_episode
from .episode import EpisodeSettings


def warm_kernels() -> float:
    """Run a few ticks of the shipped network on the compiled engine, under both arbitrations (the kernel, the
    back-link search, the planner's path search); the seconds it took."""
    start = time.perf_counter()
    network = load_network(default_network())
    for arbitration in ("fusion", "priority"):
        env, controller = network_episode(network, replace(EpisodeSettings(), arbitration=arbitration, max_time=0.5),
                                          engine_backend="compiled")
        obs, _ = env.reset(seed=0)
        controller.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(controller.act(obs))
            done = terminated or truncated
        env.close()
    return time.perf_counter() - start
