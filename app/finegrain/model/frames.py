"""The frames file of ``python -m app eval``: inputs to set, then steps to run."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from .schema import Number, _Strict


class Frame(_Strict):
    """Set ``inputs`` (input unit id to value), then run ``steps`` steps, recording each."""

    inputs: dict[str, Number] = Field(default_factory=dict)
    steps: Annotated[int, Field(ge=0)] = 1


class Frames(_Strict):
    frames: list[Frame]
