"""Sending a browser's command to the runtime, and telling that browser when it was refused."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser
from pydantic import ValidationError

from finegrain.model import NetworkError
from finegrain.model.io import problems_from_validation_error

SHOWN_PROBLEMS = 3  # lines of a refusal's notification; the count of the rest follows


def notify_refused(client: viser.ClientHandle | None, what: str, exc: Exception) -> None:
    """Show ``client`` why ``what`` was refused (the paths of what is wrong); nothing changed."""
    if client is None:
        return
    if isinstance(exc, ValidationError):  # a form's field that an edit model refused
        exc = NetworkError(problems_from_validation_error(exc))
    lines = exc.lines() if isinstance(exc, NetworkError) else [str(exc)]
    shown = lines[:SHOWN_PROBLEMS]
    if len(lines) > len(shown):  # one readable message, not a clipped wall of the same error
        shown.append(f"(and {len(lines) - len(shown)} more)")
    body = "\n".join(shown)
    client.add_notification(title=f"{what}: refused, nothing changed", body=body, color="red", auto_close_seconds=8.0)


def send(client: viser.ClientHandle | None, fn: Callable[[], Any], what: str = "command") -> None:
    """Run ``fn`` (a runtime command) for ``client``; a refusal is shown to that browser.

    No client: the event is the UI's own update of a field (the run fields following the runtime), not a
    user's command, so nothing is sent."""
    if client is None:
        return
    try:
        fn()
    except (LookupError, ValueError) as exc:  # includes NetworkError and the runtime's refusals: nothing changed
        notify_refused(client, what, exc)
