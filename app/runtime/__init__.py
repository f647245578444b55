"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from . import edits
from .edits import Edit, EditBatch, EditError
from .runtime import PreconditionFailed, Runtime, SettingsError, Snapshot

__all__ = ["Edit", "EditBatch", "EditError", "PreconditionFailed", "Runtime", "SettingsError", "Snapshot", "edits"]
