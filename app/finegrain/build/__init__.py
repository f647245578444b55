"""Building networks in code: the builder API, random networks, and (later) the paper's templates."""

from .builder import NetworkBuilder
from .random_network import random_network, random_network_data

__all__ = ["NetworkBuilder", "random_network", "random_network_data"]
