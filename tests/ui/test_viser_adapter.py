"""The viser adapter: the private name it reads is there in the installed viser, and lists real nodes."""

from __future__ import annotations

import viser

from finegrain.bench.clients import free_port
from finegrain.ui.viser_adapter import CHECKED_ON, scene_nodes


def test_the_scene_nodes_are_listed_on_the_installed_viser():
    assert viser.__version__ in CHECKED_ON, f"viser {viser.__version__}: check the adapter, then add it"
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        server.scene.add_frame("/probe", show_axes=False)
        assert "/probe" in scene_nodes(server)
    finally:
        server.stop()
