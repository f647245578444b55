"""The one thread that owns the engine and the world: commands in, immutable snapshots out."""

from finegrain.sim.warm import warm_kernels
from finegrain.studies.explain import DecisionState, contributions_of, explain, function_text, update_state

from . import edits
from .breakpoints import KINDS as BREAKPOINT_KINDS
from .breakpoints import Breakpoint
from .choices import RunChoices
from .edits import Edit, EditBatch, EditError
from .recorder import RecordingError
from .runtime import Faults, PreconditionFailed, Runtime, SettingsError, Snapshot
from .studies import LiveStudies, NotInStore, StoreError, StoreReadOnly

__all__ = ["BREAKPOINT_KINDS", "Breakpoint", "DecisionState", "Faults", "contributions_of", "explain", "function_text",
           "update_state",
           "Edit", "EditBatch", "EditError", "PreconditionFailed", "RecordingError", "RunChoices", "Runtime",
           "SettingsError", "Snapshot", "edits", "LiveStudies", "NotInStore", "StoreError", "StoreReadOnly",
           "warm_kernels"]
