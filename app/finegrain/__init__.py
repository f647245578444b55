"""Finegrain: fine-grained behavior networks for mobile robot control (Rosenblatt & Payton, 1989)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("finegrain")
except PackageNotFoundError:  # a source tree on the path without an install
    __version__ = "0+unknown"
