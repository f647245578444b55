"""Offline evaluation: run frames through a network and record every step (``python -m app eval``)."""

from __future__ import annotations

from typing import Any

from finegrain.model import Frames, Network

from .compile import CompiledNetwork
from .engine import Engine


def evaluate(net: Network | CompiledNetwork, frames: Frames) -> dict[str, Any]:
    """Set each frame's inputs, run its steps, and record the state after every step.

    Every frame is checked against the network before the first step, so a
    bad frame fails the whole run and nothing is produced.
    """
    engine = Engine(net)
    for k, frame in enumerate(frames.frames):
        for uid in frame.inputs:
            try:
                engine.input_index(uid)
            except ValueError as exc:
                raise ValueError(f"frames[{k}].inputs.{uid}: {exc}") from None
    ids = engine.compiled.unit_ids
    steps: list[dict[str, Any]] = []
    for frame in frames.frames:
        engine.set_inputs(frame.inputs)
        for _ in range(frame.steps):
            engine.step()
            steps.append(
                {
                    "step": engine.steps,
                    "outputs": dict(zip(ids, engine.outputs.tolist(), strict=True)),
                    "activations": dict(zip(ids, engine.activations.tolist(), strict=True)),
                    "tags": engine.tags(),
                }
            )
    return {"steps": steps}
