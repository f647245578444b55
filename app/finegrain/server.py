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
import time
from pathlib import Path

import uvicorn

from finegrain.api.app import create_app
from finegrain.api.gate import viser_gate
from finegrain.api.security import Access
from finegrain.model import Network, NetworkStore
from finegrain.runtime import Runtime
from finegrain.runtime.autosave import Autosaver
from finegrain.studies.service import StudyService
from finegrain.studies.store import Store


class LiveServer:
    """Everything ``serve`` runs, built and wired once: runtime, autosave, viser and the UI, the gate, the
    REST app. ``start()`` starts the UI's gate; the REST app runs where the caller wants it (``rest``)."""

    def __init__(self, network: Network, seed: int = 0, scenario: str = "random", difficulty: str = "default",
                 host: str = "127.0.0.1", port: int = 8000, viser_port: int = 8080, networks_dir: str = "networks",
                 autosave_name: str | None = None, autosave_every: int = 5, access: Access | None = None,
                 record_minutes: float = 10.0, resumed: tuple[str, Network] | None = None,
                 database: Store | None = None):
        """``database``: where versions and studies are kept (None: none; the routes say so)."""
        import viser

        from finegrain.ui.scene import LiveView, Resumed

        self.access = access or Access.for_host(host)
        # A study's network files are read from the networks folder only; its episodes leave the live loop a core.
        self.study_service = StudyService(database, base=Path(networks_dir)) if database is not None else None
        self.runtime = Runtime(network, seed=seed, scenario=scenario, difficulty=difficulty,
                               store=NetworkStore(networks_dir), record_minutes=record_minutes,
                               studies=self.study_service).start()
        self.autosaver = (Autosaver(self.runtime, autosave_name, autosave_every).start()
                          if autosave_name and autosave_every else None)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner names its private port: not for users
            self.viser = viser.ViserServer(host="127.0.0.1", port=0, label="finegrain", verbose=False)
        self.view = LiveView(self.viser, self.runtime, max_upload_bytes=self.access.max_body_bytes,
                             resumed=None if resumed is None else Resumed(*resumed)).start()
        self.gate = uvicorn.Server(uvicorn.Config(
            viser_gate(self.viser.get_port(), self.access), host=host, port=viser_port, log_level="warning",
            lifespan="off", ws="websockets-sansio", timeout_graceful_shutdown=1))  # open browsers do not hold a stop
        self._gate_thread = threading.Thread(target=self.gate.run, name="finegrain-ui-gate", daemon=True)
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else (f"[{host}]" if ":" in host else host)
        query = f"?token={self.access.token}" if self.access.token else ""
        self.ui_url, self.api_url = f"http://{shown}:{viser_port}/{query}", f"http://{shown}:{port}/{query}"
        self.app = create_app(self.runtime, ui_url=f"http://{shown}:{viser_port}/", on_shutdown=self._shutdown,
                              access=self.access)
        self.rest = uvicorn.Server(uvicorn.Config(self.app, host=host, port=port, log_level="warning", lifespan="on"))

    def start(self, timeout: float = 15.0) -> "LiveServer":
        """Start the UI's gate; raise (and stop everything) if it cannot listen, e.g. its port is taken."""
        self._gate_thread.start()
        deadline = time.monotonic() + timeout
        while not self.gate.started:
            if not self._gate_thread.is_alive() or time.monotonic() > deadline:
                self._shutdown()
                self.runtime.stop()
                raise OSError(f"the UI could not listen on port {self.gate.config.port} (in use?)")
            time.sleep(0.02)
        return self

    def _shutdown(self) -> None:
        if self.study_service is not None:
            self.study_service.close()  # the studies running stop after their episodes under way; rows stay
        if self.autosaver is not None:
            self.autosaver.stop()
        self.view.stop()
        self.gate.should_exit = True
        self._gate_thread.join(5.0)
        with contextlib.redirect_stdout(io.StringIO()):  # "(viser) Server stopped": not ours to print
            self.viser.stop()


def serve(network: Network, autosave_every: int = 5, **kw) -> None:
    from finegrain.runtime import warm_kernels

    print("finegrain: loading the engine's compiled kernels (compiling them the first time: about 20 s)...",
          flush=True)
    print(f"  ready in {warm_kernels():.1f} s", flush=True)
    live = LiveServer(network, autosave_every=autosave_every, **kw).start()
    print(f"finegrain UI:  {live.ui_url}", flush=True)
    print(f"finegrain API: {live.api_url}  (docs at /docs)", flush=True)
    if live.access.token:
        print("  off loopback: mutating API calls and the UI need this token "
              "(?token=... or Authorization: Bearer ...)", flush=True)
    if live.autosaver is not None and live.runtime.store is not None:  # an autosaver has a store
        print(f"  autosave: every {autosave_every} changes to {live.runtime.store.resolve(live.autosaver.name)}",
              flush=True)
    sys.stdout.flush()
    live.rest.run()
