"""The one place that reads a private part of viser: its scene's nodes by name.

viser 1.1 keeps no public list of the scene nodes a server holds; the soak counts them to find nodes left
behind by browsers that went. Checked on viser 1.1.1 (pinned >=1.1,<1.2); ``scene_nodes`` raises a clear error
when a viser release renames it (tests/ui/test_viser_adapter.py fails then).
"""

from __future__ import annotations

from typing import Any

CHECKED_ON = ("1.1.1",)


def scene_nodes(server: Any) -> dict[str, Any]:
    """The server's scene nodes by name (a live view: do not change it)."""
    nodes = getattr(server.scene, "_handle_from_node_name", None)
    if not isinstance(nodes, dict):
        import viser

        raise RuntimeError(f"viser {viser.__version__}: SceneApi._handle_from_node_name is gone (checked on "
                           f"{', '.join(CHECKED_ON)}); finegrain.ui.viser_adapter needs another way to list nodes")
    return nodes
