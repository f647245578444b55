"""Finegrain: fine-grained behavior networks for mobile robot control (Rosenblatt & Payton, 1989)."""

__version__ = "0.1.0"
