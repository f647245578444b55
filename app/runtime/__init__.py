"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from . import edits
from .edits import EditError
from .runtime import PreconditionFailed, Runtime, SettingsError, Snapshot

__all__ = ["EditError", "PreconditionFailed", "Runtime", "SettingsError", "Snapshot", "edits"]
