"""Format v1 of a behavior network: strict data, validation, load and dump. Imports nothing of ours."""

from .frames import Frame, Frames
from .io import (
    NetworkError,
    dump_json_schema,
    dump_network,
    load_network,
    network_json_schema,
    network_to_data,
    parse_json,
    parse_network,
    validate_model,
    validate_network,
)
from .rules import Problem
from .schema import (
    ACTIVATIONS,
    FORMAT,
    OUTPUT_FUNCTIONS,
    VERSION,
    Behavior,
    Group,
    Identity,
    Linear,
    Link,
    Network,
    Piecewise,
    Relu,
    Tanh,
    Threshold,
    Unit,
)

__all__ = [
    "ACTIVATIONS", "FORMAT", "Frame", "Frames", "OUTPUT_FUNCTIONS", "VERSION", "Behavior", "Group", "Identity", "Linear",
    "Link", "Network", "NetworkError", "Piecewise", "Problem", "Relu", "Tanh", "Threshold", "Unit",
    "dump_json_schema", "dump_network", "load_network", "network_json_schema", "network_to_data",
    "parse_json", "parse_network", "validate_model", "validate_network",
]
