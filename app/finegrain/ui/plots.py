"""The shared panel's status line and the plot of the chosen turn and speed over time."""

from __future__ import annotations

import numpy as np
import viser

from finegrain.runtime import Snapshot

PLOT_SAMPLES = 600  # the plot's last samples: 150 s at 4 Hz


def status(snap: Snapshot) -> str:
    """The status line's markdown: time, run state, where the network and the episode are, faults."""
    m = snap.metrics
    return (f"**t = {snap.time_s:.1f} s** ({'playing' if snap.playing else 'paused'}, x{snap.speed_factor:g})  \n"
            f"step {snap.step}, revision {snap.revision}, {snap.arbitration}, seed {snap.seed}, {snap.scenario}  \n"
            f"chosen turn {snap.chosen_deg:+.0f} deg, speed {snap.speed_command:.2f}  \n"
            f"collisions {m['collisions']}, VMTs {m['vmt_count']}, {m['end']}"
            + ("" if snap.drivable else "  \n*not drivable:* " + "; ".join(snap.problems))
            + (f"  \n*{snap.faults} fault(s), the run paused:* {snap.last_fault}" if snap.faults else "")
            + (f"  \n**paused by breakpoint #{snap.paused_by['id']} ({snap.paused_by['kind']}):** "
               f"{snap.paused_by['text']}" if snap.paused_by else ""))


class StatusLine:
    """One markdown line under the controls, shared by all browsers: redrawn at once when the run's state
    changes (a command: reset, play, pause, an edit, a setting), else with the plot's samples."""

    def __init__(self, gui: viser.GuiApi):
        self._markdown = gui.add_markdown("")
        self._key: tuple | None = None

    def draw(self, snap: Snapshot, sample: bool) -> None:
        key = (snap.revision, snap.seed, snap.scenario, snap.difficulty, snap.playing, snap.arbitration,
               snap.speed_factor, snap.metrics.get("end"), snap.faults, snap.drivable, snap.tick == 0)
        if key == self._key and not sample:
            return
        self._key = key
        text = status(snap)
        if text != self._markdown.content:
            self._markdown.content = text


class TurnSpeedPlot:
    """The chosen turn (degrees) and the speed command over time, in its own folder."""

    def __init__(self, gui: viser.GuiApi):
        with gui.add_folder("Plot: chosen turn and speed"):
            self._plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=({"label": "time (s)"}, {"label": "chosen turn (deg)", "stroke": "#1f6fd0", "scale": "deg"},
                        {"label": "speed", "stroke": "#d04020", "scale": "speed"}),
                scales={"x": {"time": False, "auto": True}, "deg": {"range": [-90, 90]}, "speed": {"range": [0, 1]}},
                aspect=1.6)
        self._history: list[tuple[float, float, float]] = []  # (time, chosen turn, speed)

    def sample(self, snap: Snapshot) -> bool:
        """Add ``snap``'s point and redraw; a reset (time went back) starts over. True when it redrew."""
        if self._history and snap.time_s < self._history[-1][0]:
            self._history = []
        if self._history and snap.time_s == self._history[-1][0]:  # paused: nothing new
            return False
        self._history = (self._history + [(snap.time_s, snap.chosen_deg, snap.speed_command)])[-PLOT_SAMPLES:]
        if len(self._history) < 2:
            return False
        h = np.array(self._history)
        self._plot.data = (h[:, 0], h[:, 1], h[:, 2])
        return True

    def show(self, times: np.ndarray, turns: np.ndarray, speeds: np.ndarray) -> None:
        """Plot a recorded stretch instead (a scrubbed tick's last samples); live sampling starts over after."""
        self._history = []
        if len(times) >= 2:
            self._plot.data = (times[-PLOT_SAMPLES:], turns[-PLOT_SAMPLES:], speeds[-PLOT_SAMPLES:])
