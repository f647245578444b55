"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from . import edits
from .choices import RunChoices
from .edits import Edit, EditBatch, EditError
from .recorder import RecordingError
from .runtime import PreconditionFailed, Runtime, SettingsError, Snapshot

__all__ = ["Edit", "EditBatch", "EditError", "PreconditionFailed", "RecordingError", "RunChoices", "Runtime",
           "SettingsError", "Snapshot", "edits"]
