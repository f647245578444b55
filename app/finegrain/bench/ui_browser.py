"""``finegrain bench ui --browser``: frames per second a real browser renders, paused and playing.

A real runtime runs ``networks/paper.json``, a real viser server draws it
through the UI's ``LiveView`` at 20 frames a second, and Debian chromium
(headless, software WebGL: SwiftShader, as on a machine without a GPU) opens
the page at 1280x720. A script added to the page before viser's counts the
animation frames in which WebGL drew anything: viser renders on demand, so
that is the rate at which the user sees the scene change. Measured paused
(nothing in the scene changes: the GUI stream only) and playing.
"""

from __future__ import annotations

import contextlib
import io
import time
from pathlib import Path
from typing import Any

import viser

from finegrain.model import load_network
from finegrain.resources import default_network
from finegrain.runtime import Runtime
from finegrain.ui.scene import LiveView

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Counts the animation frames with at least one WebGL draw call (a render), and their times.
COUNT_RENDERS = """
(() => {
  const st = window.__fgRenders = {frames: 0, drew: false};
  const wrap = (ctx) => {
    if (!ctx || ctx.__fgWrapped) return ctx;
    ctx.__fgWrapped = true;
    for (const name of ["drawElements", "drawArrays", "drawElementsInstanced", "drawArraysInstanced"]) {
      const f = ctx[name];
      if (f) ctx[name] = function (...a) { st.drew = true; return f.apply(this, a); };
    }
    return ctx;
  };
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, ...a) {
    const ctx = getContext.call(this, type, ...a);
    return type === "webgl2" || type === "webgl" ? wrap(ctx) : ctx;
  };
  const loop = () => { if (st.drew) { st.frames += 1; st.drew = false; } requestAnimationFrame(loop); };
  requestAnimationFrame(loop);
})();
"""


def _fps(page, seconds: float, zoom: bool = False) -> float:
    """Renders per second over ``seconds``; with ``zoom``, while the mouse wheel zooms in and out (a user's
    interaction: what "paused" feels like)."""
    start = page.evaluate("window.__fgRenders.frames")
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < seconds:
        if zoom:
            page.mouse.move(640, 360)
            page.mouse.wheel(0, 40 if (k // 5) % 2 else -40)
            k += 1
        page.wait_for_timeout(100)
    return (page.evaluate("window.__fgRenders.frames") - start) / (time.monotonic() - t0)


def measure(seconds: float = 8.0, width: int = 1280, height: int = 720) -> dict[str, Any]:
    """fps rendered by chromium paused and playing, on the paper network at ``width`` x ``height``."""
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"bench ui --browser needs Debian chromium at {CHROMIUM}")
    runtime = Runtime(load_network(default_network()), seed=0, scenario="random", playing=False).start()
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: not this benchmark's output
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    view = LiveView(server, runtime).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.add_init_script(COUNT_RENDERS)
            page.goto(f"http://127.0.0.1:{server.get_port()}/")
            page.get_by_role("button", name="Play").first.wait_for(timeout=60000)
            page.wait_for_timeout(5000)  # the initial scene, its first renders
            paused = _fps(page, seconds)
            zooming = _fps(page, seconds, zoom=True)
            runtime.play()
            page.wait_for_timeout(1000)
            playing = _fps(page, seconds)
            sim_time = runtime.snapshot().time_s
            browser.close()
    finally:
        view.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        runtime.stop()
    return {"viewport": f"{width}x{height}", "fps_paused": round(paused, 2),
            "fps_paused_zooming": round(zooming, 2), "fps_playing": round(playing, 2),
            "seconds": seconds, "sim_time_s": round(sim_time, 1)}


def format(row: dict[str, Any]) -> str:
    return (f"chromium, software WebGL, {row['viewport']}, paper network ({row['seconds']:g} s each):\n"
            f"  {row['fps_paused']:.1f} fps paused, {row['fps_paused_zooming']:.1f} fps paused while zooming, "
            f"{row['fps_playing']:.1f} fps playing (target: at least 15 fps playing)")
