"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from finegrain.studies.explain import DecisionState, contributions_of, explain, function_text, update_state

from . import edits
from .breakpoints import KINDS as BREAKPOINT_KINDS
from .breakpoints import Breakpoint
from .choices import RunChoices
from .edits import Edit, EditBatch, EditError
from .recorder import RecordingError
from .runtime import Faults, PreconditionFailed, Runtime, SettingsError, Snapshot

__all__ = ["BREAKPOINT_KINDS", "Breakpoint", "DecisionState", "Faults", "contributions_of", "explain", "function_text",
           "update_state",
           "Edit", "EditBatch", "EditError", "PreconditionFailed", "RecordingError", "RunChoices", "Runtime",
           "SettingsError", "Snapshot", "edits"]
