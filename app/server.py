"""``python -m app serve``: the runtime, the viser UI and the REST API in one process.

viser serves its page and websocket from its own thread; it cannot be
mounted in FastAPI and checks neither Host nor Origin. So viser listens on a
free loopback port only, and the UI's public port is the gate (``api.gate``,
a second uvicorn in a thread) that checks Host, Origin and the token and
passes the rest through. uvicorn re-raises SIGINT/SIGTERM after ``run()``
returns, so all cleanup happens in the REST app's lifespan: autosave's last
save, the runtime, the UI thread, the gate, viser.
"""

from __future__ import annotations

import contextlib
import io
import sys
import threading

import uvicorn

from app.api.app import create_app
from app.api.gate import viser_gate
from app.api.security import Access
from app.model import Network, NetworkStore
from app.runtime import Runtime
from app.runtime.autosave import Autosaver


def serve(network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
          host: str = "127.0.0.1", port: int = 8000, viser_port: int = 8080, networks_dir: str = "networks",
          autosave_name: str | None = None, autosave_every: int = 5, access: Access | None = None) -> None:
    import viser

    from app.ui.scene import LiveView

    access = access or Access.for_host(host)
    runtime = Runtime(network, seed=seed, scenario=scenario, difficulty=difficulty,
                      store=NetworkStore(networks_dir)).start()
    autosaver = Autosaver(runtime, autosave_name, autosave_every).start() if autosave_name and autosave_every else None
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner names its private port: not for users
        ui_server = viser.ViserServer(host="127.0.0.1", port=0, label="finegrain", verbose=False)
    view = LiveView(ui_server, runtime, max_upload_bytes=access.max_body_bytes).start()
    gate = uvicorn.Server(uvicorn.Config(viser_gate(ui_server.get_port(), access), host=host, port=viser_port,
                                         log_level="warning", lifespan="off", ws="websockets-sansio",
                                         timeout_graceful_shutdown=1))  # open browsers do not hold up a stop
    gate_thread = threading.Thread(target=gate.run, name="finegrain-ui-gate", daemon=True)
    gate_thread.start()
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    query = f"?token={access.token}" if access.token else ""
    ui_url = f"http://{shown}:{viser_port}/"

    def shutdown() -> None:
        if autosaver is not None:
            autosaver.stop()
        view.stop()
        gate.should_exit = True
        gate_thread.join(5.0)
        ui_server.stop()

    app = create_app(runtime, ui_url=ui_url, on_shutdown=shutdown, access=access)
    print(f"finegrain UI:  {ui_url}{query}", flush=True)
    print(f"finegrain API: http://{shown}:{port}/{query}  (docs at /docs)", flush=True)
    if access.token:
        print("  off loopback: mutating API calls and the UI need this token "
              "(?token=... or Authorization: Bearer ...)", flush=True)
    if autosaver is not None:
        print(f"  autosave: every {autosave_every} changes to {runtime.store.resolve(autosave_name)}", flush=True)
    sys.stdout.flush()
    uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="on")).run()
