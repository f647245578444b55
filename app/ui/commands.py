"""Sending a browser's command to the runtime, and telling that browser when it was refused."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser
from pydantic import ValidationError

from app.model import NetworkError
from app.model.io import problems_from_validation_error


def notify_refused(client: viser.ClientHandle | None, what: str, exc: Exception) -> None:
    """Show ``client`` why ``what`` was refused (the paths of what is wrong); nothing changed."""
    if client is None:
        return
    if isinstance(exc, ValidationError):  # a form's field that an edit model refused
        exc = NetworkError(problems_from_validation_error(exc))
    body = "\n".join(exc.lines()[:8]) if isinstance(exc, NetworkError) else str(exc)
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
