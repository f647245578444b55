"""Studies: versions of networks, many seeded episodes per version, results with intervals, rows that replay.

Between the runtime and the simulation: the command line, the REST API, the UI and the runtime use it; it uses
the simulation, the engine and the model. Everything persistent is in one SQLite file (``store.Store``).
"""

from .runner import Cell, Episode, ResolvedStudy, resolve, run_study, settings_of
from .spec import SpecError, StudySpec, load_spec, parse_seeds, validate_spec
from .stats import summarize
from .store import Store, StoreError, default_path
from .versions import NetworkDiff, Version, diff, version_id

__all__ = ["Cell", "Episode", "NetworkDiff", "ResolvedStudy", "SpecError", "Store", "StoreError", "StudySpec",
           "Version", "default_path", "diff", "load_spec", "parse_seeds", "resolve", "run_study", "settings_of",
           "summarize", "validate_spec", "version_id"]
