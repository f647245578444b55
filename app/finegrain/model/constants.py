"""Literals and limits shared by every room (engine, simulation, runtime, API, UI, CLI). Imports nothing."""

ARBITRATIONS = ("fusion", "priority")  # fusion: votes summed (the paper); priority: the subsumption baseline
DEFAULT_ARBITRATION = "fusion"
SPEED_FACTOR_RANGE = (0.1, 10.0)  # live run speed, times real time
# Engine backends (finegrain/engine): "auto" runs the compiled kernel when numba imports, else numpy.
ENGINE_BACKENDS = ("auto", "numpy", "compiled")
