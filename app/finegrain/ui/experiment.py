"""Shared controls of experiments: breakpoints on the run, injected faults, and the notice when a breakpoint
pauses the run (which one, and why). Breakpoints on one unit and clamps are set from the inspector."""

from __future__ import annotations

import viser
from pydantic import TypeAdapter

from finegrain.model import Network
from finegrain.runtime import Breakpoint, Faults, Runtime, Snapshot

from .commands import send
from .controls import plain

_breakpoint = TypeAdapter(Breakpoint).validate_python


def _rays(text: str, name: str) -> list[int]:
    """``"3, 7"`` -> [3, 7]; a ValueError names the field."""
    try:
        return [int(part) for part in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"{name}: expected ray indices such as 3, 7 (got {text!r})") from None


def breakpoint_text(snap: Snapshot) -> str:
    """Every breakpoint in one line each, and the one that paused the run."""
    lines = []
    for bp in snap.breakpoints:
        extra = ", ".join(f"{k} {v}" for k, v in bp.items() if k not in ("id", "kind"))
        lines.append(f"#{bp['id']} {plain(bp['kind'])}" + (f" ({plain(extra)})" if extra else ""))
    if snap.paused_by:
        p = snap.paused_by
        lines.insert(0, f"**paused by #{p['id']} {plain(p['kind'])}:** {plain(p['text'])}")
    return "  \n".join(lines) or "*no breakpoints*"


class BreakpointControls:
    """The "Breakpoints" folder: conditions on the whole run, the list, and removing them."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.runtime = runtime
        with gui.add_folder("Breakpoints"):
            self._add(gui, "Break when the turn changes", lambda: {"kind": "turn_changes"})
            self._add(gui, "Break on a collision", lambda: {"kind": "collision"})
            self.seconds = gui.add_slider("Stood still for (s)", min=0.5, max=30.0, step=0.5, initial_value=3.0)
            self._add(gui, "Break when stopped", lambda: {"kind": "stopped", "seconds": float(self.seconds.value)})
            behaviors = [b.id for b in runtime.snapshot().network.behaviors] or ["-"]
            self.behavior = gui.add_dropdown("Behavior", tuple(behaviors), initial_value=behaviors[0])
            self._add(gui, "Break when its votes flip the winner",
                      lambda: {"kind": "behavior_flips", "behavior": self.behavior.value})
            gui.add_button("Remove all breakpoints").on_click(lambda event: send(event.client, self.remove_all))
            self._list = gui.add_markdown("*no breakpoints*")
        self._shown: tuple | None = None
        self._network: Network | None = None

    def _add(self, gui: viser.GuiApi, label: str, body) -> None:
        gui.add_button(label).on_click(
            lambda event: send(event.client, lambda: self.runtime.add_breakpoint(_breakpoint(body())), "breakpoint"))

    def remove_all(self) -> None:
        for bp in self.runtime.breakpoints():
            self.runtime.remove_breakpoint(bp["id"])

    @property
    def text(self) -> str:
        return self._list.content

    def draw(self, snap: Snapshot) -> None:
        key = (snap.breakpoints, snap.paused_by and tuple(snap.paused_by.items()))
        if key != self._shown:
            self._shown = key
            self._list.content = breakpoint_text(snap)
        if snap.network is not self._network:
            self._network = snap.network
            ids = tuple(b.id for b in snap.network.behaviors) or ("-",)
            if tuple(self.behavior.options) != ids:
                self.behavior.options = ids


class FaultControls:
    """The "Faults" folder: what is wrong with the vehicle, applied live as a whole."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime):
        self.runtime = runtime
        with gui.add_folder("Faults", expand_by_default=False):
            self.dead_blocked = gui.add_text("Dead rays, blocked at 0 m", initial_value="")
            self.dead_clear = gui.add_text("Dead rays, clear", initial_value="")
            self.stuck = gui.add_text("Stuck rays", initial_value="")
            self.noise = gui.add_slider("Range noise (m)", min=0.0, max=5.0, step=0.05, initial_value=0.0)
            self.dropout = gui.add_slider("VMT dropout", min=0.0, max=1.0, step=0.05, initial_value=0.0)
            self.delay = gui.add_slider("VMT delay (ticks)", min=0, max=40, step=1, initial_value=0)
            self.turn_scale = gui.add_slider("Turn rate scale", min=0.0, max=2.0, step=0.05, initial_value=1.0)
            self.turn_bias = gui.add_slider("Turn bias (deg/s)", min=-45.0, max=45.0, step=1.0, initial_value=0.0)
            self.speed_scale = gui.add_slider("Speed scale", min=0.0, max=1.0, step=0.05, initial_value=1.0)
            gui.add_button("Apply faults").on_click(lambda event: send(event.client, self.apply, "faults"))
            gui.add_button("Clear faults").on_click(lambda event: send(event.client, self.clear, "faults"))
        self._shown: dict | None = None

    def faults(self) -> Faults:
        return Faults(dead_blocked=_rays(self.dead_blocked.value, "dead rays, blocked"),
                      dead_clear=_rays(self.dead_clear.value, "dead rays, clear"),
                      stuck=_rays(self.stuck.value, "stuck rays"), range_noise_m=float(self.noise.value),
                      dropout=float(self.dropout.value), vmt_delay_ticks=int(self.delay.value),
                      turn_scale=float(self.turn_scale.value), turn_bias_deg_s=float(self.turn_bias.value),
                      speed_scale=float(self.speed_scale.value))

    def apply(self) -> None:
        self.runtime.set_sim_faults(self.faults())

    def clear(self) -> None:
        self.runtime.set_sim_faults(Faults())

    def draw(self, snap: Snapshot) -> None:
        """Show the faults in force when they change (from any browser or the REST API)."""
        if snap.sim_faults == self._shown or not snap.sim_faults:
            return
        self._shown = f = dict(snap.sim_faults)
        rays = {k: ", ".join(map(str, f[k])) for k in ("dead_blocked", "dead_clear", "stuck")}
        self.dead_blocked.value = rays["dead_blocked"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.dead_clear.value = rays["dead_clear"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.stuck.value = rays["stuck"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.noise.value = f["range_noise_m"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.dropout.value = f["dropout"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.delay.value = f["vmt_delay_ticks"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.turn_scale.value = f["turn_scale"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.turn_bias.value = f["turn_bias_deg_s"]  # type: ignore[misc]  # viser: setter hidden from mypy
        self.speed_scale.value = f["speed_scale"]  # type: ignore[misc]  # viser: setter hidden from mypy


class PauseNotice:
    """Tells every browser, once, which breakpoint paused the run and why."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self._shown: dict | None = None

    def draw(self, snap: Snapshot) -> None:
        p = snap.paused_by
        if p == self._shown:
            return
        self._shown = p
        if p is None:
            return
        for client in self.server.get_clients().values():
            client.add_notification(title=f"Paused by breakpoint #{p['id']} ({p['kind']})", body=p["text"],
                                    color="yellow", auto_close_seconds=15.0)
