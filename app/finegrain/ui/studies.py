"""The Studies folder of the shared panel: run a study of the running network against a version, the other
arbitration or a level of competence off, on seeds of a difficulty, while the live simulation keeps running; its
progress, summary (success with its interval per cell, paired sign tests), plot and rows, a page at a time,
sorted and filtered by end reason. A row's button loads exactly that episode into the live runtime and opens
the timeline at the tick its failure began.

The panel's own thread polls the study (a progress read is one SQL count) and redraws what changed; the summary
and the plot are made again only when rows were added, at most every ``SUMMARY_EVERY_S``.
"""

from __future__ import annotations

import base64
import html
import threading
import time
from collections.abc import Callable
from typing import Any

import viser

from finegrain.runtime import LiveStudies, Runtime, StoreError

from .commands import notify_refused

PAGE_ROWS = 10  # row buttons a page: a 10,000-row study is 1,000 pages, each one SQL query
POLL_S = 0.5
SUMMARY_EVERY_S = 3.0
ENDS = ("all", "goal", "time", "stuck")
ORDERS = ("row", "seed", "time_s", "collisions", "path_length_m", "longest_standstill_s", "failure_tick", "end")


def guarded(client: viser.ClientHandle | None, fn: Callable[[], Any], what: str) -> None:
    """Run a user's command; a refusal (a bad field, a missing version, a read-only database) is shown to them."""
    if client is None:
        return
    try:
        fn()
    except (LookupError, ValueError, StoreError) as exc:
        notify_refused(client, what, exc)


def row_label(r: dict[str, Any]) -> str:
    """``row 5 · seed 2 · stuck: standstill at tick 320 · 23.10 s · priority · paper``: a row as its button says
    it (what tells rows apart first: the panel is narrow)."""
    end = r["end"] if r["end"] != "stuck" or not r["stuck_reason"] else f"stuck: {r['stuck_reason']}"
    at = f" at tick {r['failure_tick']}" if r["failure_tick"] is not None and not r["reached_goal"] else ""
    time_s = f"{r['time_s']:.2f} s" if r["time_s"] is not None else "-"
    return f"row {r['row']} · seed {r['seed']} · {end}{at} · {time_s} · {r['arbitration']} · {r['network']}"


def summary_html(status: dict[str, Any]) -> str:
    """The cells (success with its 95 % interval, median time, ends) and the paired tests, as a small table."""
    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:.0f}"
    lines = ["<table style='font-size:11px;border-collapse:collapse'><tr><th align=left>cell</th><th>goal %</th>"
             "<th>95 %</th><th>median s</th><th align=left>ends</th></tr>"]
    for c in status["cells"]:
        med = "-" if c.get("median_time_s") is None else f"{c['median_time_s']:.1f}"
        ends = ", ".join(f"{k} {v}" for k, v in c["ends"].items())
        lines.append(f"<tr><td>{html.escape(c['network'])} {c['arbitration']}</td>"
                     f"<td align=center>{pct(c['success_rate'])}</td>"
                     f"<td align=center>{pct(c['success_low'])}-{pct(c['success_high'])}</td>"
                     f"<td align=center>{med}</td><td>{html.escape(ends)}</td></tr>")
    lines.append("</table>")
    for p in status["paired"]:
        lines.append(f"<div style='font-size:11px'>by {p['differs_in']} on {p['seeds']} seeds: a won {p['a_won']}, "
                     f"b won {p['b_won']}, sign test p = {p['p_value']:.3g}</div>")
    return "".join(lines)


class StudiesPanel:
    """The "Studies" folder; ``on_replayed(tick)`` opens the timeline at a replayed row's tick."""

    def __init__(self, gui: viser.GuiApi, runtime: Runtime, on_replayed: Callable[[int], None]):
        self.gui, self.runtime, self.on_replayed = gui, runtime, on_replayed
        self.studies: LiveStudies | None = runtime.studies
        self._lock = threading.Lock()
        self.study_id: str | None = None
        self.page = 0
        self._shown: tuple | None = None  # (study, done, end, order, descending, page) the rows show
        self._summarized: tuple[int, float] = (-1, 0.0)  # rows done at the last summary, and when
        self._row_buttons: list[Any] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="finegrain-ui-studies", daemon=True)
        with gui.add_folder("Studies", expand_by_default=False):
            if self.studies is None:
                gui.add_markdown("*this server keeps no database: no studies*")
                return
            choices = runtime.choices()
            self._against = self.studies.against_choices()
            self.against = gui.add_dropdown("Against", options=tuple(label for _, label in self._against))
            self.difficulty = gui.add_dropdown("Study difficulty", options=tuple(choices.difficulties),
                                               initial_value="default")
            self.seeds = gui.add_text("Seeds", initial_value="0-19", hint='"0-99", "1,5,9" or "0-9,20-29"')
            self.run_button = gui.add_button("Run study")
            self.cancel_button = gui.add_button("Cancel study", disabled=True)
            self.progress = gui.add_progress_bar(0.0)
            self.status_md = gui.add_markdown("*no study yet: the running network against another, on many seeds*")
            self.summary = gui.add_html("")
            self.plot = gui.add_html("")
            self.end = gui.add_dropdown("End reason", options=ENDS, initial_value="all")
            self.order = gui.add_dropdown("Sort by", options=ORDERS, initial_value="row")
            self.descending = gui.add_checkbox("Descending", initial_value=False)
            self.pages = gui.add_button_group("Rows", ("< page", "page >"))
            self.page_md = gui.add_markdown("")
            self.rows_folder = gui.add_folder("Rows (click: replay it)")
        self.run_button.on_click(lambda e: guarded(e.client, self.start, "run study"))
        self.cancel_button.on_click(lambda e: guarded(e.client, self.cancel, "cancel study"))
        self.pages.on_click(lambda e: self.turn(-1 if self.pages.value == "< page" else 1))
        for field in (self.end, self.order, self.descending):
            field.on_update(lambda _e: self.turn(None))

    def start_thread(self) -> StudiesPanel:
        if self.studies is not None:
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)

    # --- commands (viser's threads, tests) -------------------------------------------------------

    def start(self) -> str:
        """Start the study the fields describe; its id."""
        assert self.studies is not None  # no buttons without a database
        self._against = self.studies.against_choices()
        labels = [label for _, label in self._against]
        chosen = self._against[labels.index(self.against.value)][0] if self.against.value in labels else ""
        study_id = self.studies.start_against(chosen, str(self.difficulty.value), str(self.seeds.value).strip())
        with self._lock:
            self.study_id, self.page, self._shown, self._summarized = study_id, 0, None, (-1, 0.0)
        return study_id

    def cancel(self) -> None:
        if self.studies is not None and self.study_id is not None:
            self.studies.cancel(self.study_id)

    def turn(self, pages: int | None) -> None:
        """A page on or back (None: the filter or the order changed: back to the first page)."""
        with self._lock:
            self.page = 0 if pages is None else max(0, self.page + pages)
            self._shown = None

    def replay(self, client: viser.ClientHandle | None, row: int) -> None:
        """Load row ``row``'s episode into the live runtime, paused at its failure; the timeline opens there."""
        assert self.studies is not None and self.study_id is not None
        out = self.studies.replay(self.study_id, row)
        self.on_replayed(out["tick"])
        if client is not None:
            where = "where its failure began" if out["failure_tick"] is not None else "at its start"
            client.add_notification(title=f"row {row} loaded", body=f"seed {out['seed']}, paused at tick "
                                    f"{out['tick']} {where}; Play runs it to its end", auto_close_seconds=6.0)

    # --- the panel's thread ----------------------------------------------------------------------

    def _run(self) -> None:
        polls = 0
        while not self._stop.wait(POLL_S):
            polls += 1
            try:
                if polls % 10 == 0:
                    self._refresh_against()
                self.refresh()
            except (LookupError, StoreError):  # the study went (another database?): keep polling
                pass

    def _refresh_against(self) -> None:
        """The "Against" choices follow the versions stored since (here, over REST, by the command line)."""
        assert self.studies is not None
        against = self.studies.against_choices()
        if against != self._against:
            keep = self.against.value
            self._against = against
            self.against.options = tuple(label for _, label in against)
            if keep in self.against.options:
                self.against.value = keep  # type: ignore[misc]  # viser: setter hidden from mypy

    def refresh(self) -> None:
        """Progress every poll; the page of rows when it changed; the summary and plot when rows were added."""
        with self._lock:
            study_id, page = self.study_id, self.page
        if study_id is None or self.studies is None:
            return
        p = self.studies.progress(study_id)
        self.progress.value = 100.0 * p["done"] / max(1, p["total"])  # type: ignore[misc]  # viser: setter hidden
        error = f" ({p['error']})" if p["error"] else ""
        self.status_md.content = f"**study {p['id']}** {p['status']}{error}: {p['done']} of {p['total']} episodes"
        self.cancel_button.disabled = p["status"] not in ("queued", "running")
        done_at, when = self._summarized
        finished = p["status"] not in ("queued", "running")
        if p["done"] != done_at and (finished or time.monotonic() - when > SUMMARY_EVERY_S):
            self._summarized = (p["done"], time.monotonic())
            self.summary.content = summary_html(self.studies.status(study_id))
            if p["done"]:
                png = base64.b64encode(self.studies.plot_png(study_id)).decode()
                self.plot.content = f"<img style='width:100%' src='data:image/png;base64,{png}'>"
        self._draw_rows(study_id, page, p["done"])

    def _replay_of(self, row: int) -> Callable[[Any], None]:
        def clicked(event: Any) -> None:
            guarded(event.client, lambda: self.replay(event.client, row), f"replay row {row}")
        return clicked

    def _draw_rows(self, study_id: str, page: int, done: int) -> None:
        assert self.studies is not None
        end = None if self.end.value == "all" else str(self.end.value)
        key = (study_id, done, end, self.order.value, bool(self.descending.value), page)
        if key == self._shown:
            return
        self._shown = key
        count = self.studies.count_rows(study_id, end)
        pages = max(1, -(-count // PAGE_ROWS))
        page = min(page, pages - 1)
        rows = self.studies.rows(study_id, end, str(self.order.value), bool(self.descending.value),
                                 page * PAGE_ROWS, PAGE_ROWS)
        self.page_md.content = f"page {page + 1} of {pages} ({count} rows{'' if end is None else ' ' + end})"
        for b in self._row_buttons:
            b.remove()
        self._row_buttons = []
        with self.rows_folder:
            for r in rows:
                button = self.gui.add_button(row_label(r), color=None if r["reached_goal"] else "red")
                button.on_click(self._replay_of(r["row"]))
                self._row_buttons.append(button)
