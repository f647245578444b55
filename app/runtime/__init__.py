"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from . import edits
from .choices import RunChoices
from .edits import Edit, EditBatch, EditError
from .runtime import PreconditionFailed, Runtime, SettingsError, Snapshot

__all__ = ["Edit", "EditBatch", "EditError", "PreconditionFailed", "RunChoices", "Runtime", "SettingsError",
           "Snapshot", "edits"]
