"""``python -m app serve``: the runtime, the viser UI and the REST API (uvicorn) in one process.

viser serves its page and websocket on its own port from its own thread; it
cannot be mounted in FastAPI, so uvicorn runs beside it on another port.
uvicorn re-raises SIGINT/SIGTERM after ``run()`` returns, so all cleanup
happens in the FastAPI lifespan: runtime, UI thread, viser server.
"""

from __future__ import annotations

import uvicorn

from app.api.app import create_app
from app.model import Network
from app.runtime import Runtime


def serve(network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
          host: str = "127.0.0.1", port: int = 8000, viser_port: int = 8080) -> None:
    import viser

    from app.ui.scene import LiveView

    runtime = Runtime(network, seed=seed, scenario=scenario, difficulty=difficulty).start()
    ui_server = viser.ViserServer(host=host, port=viser_port, label="finegrain", verbose=False)
    view = LiveView(ui_server, runtime).start()
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    ui_url = f"http://{shown}:{ui_server.get_port()}/"

    def shutdown() -> None:
        view.stop()
        ui_server.stop()

    app = create_app(runtime, ui_url=ui_url, on_shutdown=shutdown)
    print(f"finegrain UI:  {ui_url}", flush=True)
    print(f"finegrain API: http://{shown}:{port}/  (docs at /docs)", flush=True)
    uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="on")).run()
