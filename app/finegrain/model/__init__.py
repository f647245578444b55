"""Format v1 of a behavior network: strict data, validation, load and dump. Imports nothing of ours."""

from .fastload import LinkEnds, link_ends
from .frames import Frame, Frames
from .io import (
    NetworkError,
    dump_fragment,
    dump_json_schema,
    dump_network,
    error_path,
    load_fragment,
    load_network,
    merge_fragment,
    merge_fragment_data,
    network_json_schema,
    network_to_data,
    parse_json,
    parse_network,
    plain_parse_network,
    validate_model,
    validate_network,
    without_cyclic_gc,
)
from .rules import Problem
from .schema import (
    ACTIVATIONS,
    FORMAT,
    OUTPUT_FUNCTIONS,
    VERSION,
    Behavior,
    Fragment,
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
from .store import NetworkStore, StoreError, atomic_write, backup_of, load_or_recover

__all__ = [
    "ACTIVATIONS", "FORMAT", "Frame", "Frames", "OUTPUT_FUNCTIONS", "VERSION", "Behavior", "Fragment", "Group",
    "Identity", "Linear", "Link", "Network", "NetworkError", "Piecewise", "Problem", "Relu", "Tanh", "Threshold",
    "Unit",
    "dump_fragment", "dump_json_schema", "load_fragment", "merge_fragment", "merge_fragment_data", "dump_network",
    "error_path", "load_network", "network_json_schema", "network_to_data",
    "parse_json", "parse_network", "plain_parse_network", "validate_model", "validate_network",
    "LinkEnds", "link_ends", "without_cyclic_gc",
    "NetworkStore", "StoreError", "atomic_write", "backup_of", "load_or_recover",
]
