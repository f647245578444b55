"""Sweeps: in parallel and on Ray the rows of one by one, a failing episode reported with its seed; on disk: the
output checked before the first episode, rows kept as episodes end, --resume, the plot."""

from __future__ import annotations

import csv
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from finegrain.sim import sweep as sw
from finegrain.sim.episode import EpisodeSettings
from finegrain.sim.sweep import run_one, sweep
from tests.waiting import until

NETWORKS = Path(__file__).resolve().parents[2] / "networks"
PAPER = NETWORKS / "paper.json"
FAST = ("--max-time", "30", "--quiet")


def cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "finegrain", *args], capture_output=True, text=True, **kw)


def pairs(path: Path) -> list[tuple[str, str]]:
    return [(r["arbitration"], r["seed"]) for r in csv.DictReader(path.open())]


@pytest.mark.slow
def test_a_sweep_into_a_new_folder_writes_its_csv_and_png(tmp_path):
    out = tmp_path / "results" / "deeper" / "run1.csv"
    r = cli("sweep", "--seeds", "0-1", "--workers", "1", "--out", str(out), *FAST)
    assert r.returncode == 0, r.stderr
    assert pairs(out) == [("fusion", "0"), ("fusion", "1")]
    assert out.with_suffix(".png").stat().st_size > 1000
    assert f"plot: {out.with_suffix('.png')}" in r.stdout


@pytest.mark.slow
def test_an_unwritable_out_is_one_line_and_exit_2_before_any_episode(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    for out, why in ((blocker / "deeper" / "run.csv", f"{blocker} is a file, not a folder"),
                     (tmp_path, "it is a folder, not a file")):
        r = cli("sweep", "--seeds", "0", "--workers", "1", "--out", str(out), *FAST)
        assert r.returncode == 2, r.stderr
        assert r.stdout == "" and r.stderr == f"error: --out: cannot write {out}: {why}\n"


def test_rows_are_in_the_csv_as_episodes_end(tmp_path):
    out = tmp_path / "r.csv"
    settings = EpisodeSettings(max_time=20)
    log, done = sw.open_results(out, str(PAPER), settings, resume=False)
    seen: list[int] = []

    def finished(row):
        log.write(row)
        seen.append(len(sw.read_csv(out)))

    with log:
        sw.sweep(str(PAPER), settings, [0, 1, 2], ["fusion"], workers=1, progress=finished)
    assert done == [] and seen == [1, 2, 3]


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_an_interrupted_sweep_keeps_its_rows_and_resume_runs_only_the_rest(tmp_path, workers):
    out = tmp_path / "r.csv"
    # Far more episodes than can run before the timeout: Ctrl-C must drop the ones not started.
    args = ("sweep", "--seeds", "0-9999", "--workers", workers, "--out", str(out), "--max-time", "300", "--quiet")
    proc = subprocess.Popen([sys.executable, "-m", "finegrain", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        until(lambda: (out.exists() and len(sw.read_csv(out)) >= 2) or proc.poll() is not None, 300)
        assert proc.poll() is None and len(sw.read_csv(out)) >= 2, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: the sweep and its worker processes
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err and "--resume" in err
    kept = sorted(sw.read_csv(out), key=lambda r: r["seed"])
    assert len(kept) >= 2
    n, last = len(kept), kept[-1]["seed"]
    # Resume on a smaller range: the kept rows stay, only the missing seeds run.
    r = cli("sweep", "--seeds", f"0-{last + 2}", "--workers", "2", "--out", str(out), "--max-time", "300",
            "--quiet", "--resume")
    assert r.returncode == 0, r.stderr
    assert f"resuming {out}: {n} rows done, {last + 3 - n} episodes to run" in r.stdout
    rows = sw.read_csv(out)
    assert [r["seed"] for r in rows] == list(range(last + 3))
    assert [r for r in rows if r["seed"] in {k["seed"] for k in kept}] == kept
    fresh = sw.sweep(str(PAPER), EpisodeSettings(max_time=300), list(range(last + 3)), ["fusion"], workers=1)
    assert [{k: r[k] for k in sw.COLUMNS} for r in fresh] == rows


@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_an_in_process_sweep_ends_it(tmp_path):
    """Ctrl-C at seeded random moments, six times: each sweep exits (130) within seconds. Before the handler that
    defers it to the end of the episode, one Ctrl-C in about five was lost and the sweep ran on."""
    rng = random.Random(3)
    for k in range(6):
        out = tmp_path / f"r{k}.csv"
        proc = subprocess.Popen([sys.executable, "-m", "finegrain", "sweep", "--seeds", "0-9999", "--workers", "1",
                                 "--out", str(out), "--max-time", "300", "--quiet"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            until(lambda out=out, proc=proc: (out.exists() and len(sw.read_csv(out)) >= 1) or proc.poll() is not None,
                  300)
            assert proc.poll() is None and len(sw.read_csv(out)) >= 1, proc.communicate()
            time.sleep(rng.uniform(0.0, 1.5))  # a seeded random moment of the sweep: time passes on purpose
            os.killpg(proc.pid, signal.SIGINT)
            _, err = proc.communicate(timeout=60)
        finally:
            proc.kill()
        assert proc.returncode == 130 and "--resume" in err, (k, err)


@pytest.mark.slow
def test_resume_reruns_failed_and_cut_short_rows_and_refuses_another_sweeps_csv(tmp_path):
    out = tmp_path / "r.csv"
    settings = EpisodeSettings(max_time=20)
    rows = sw.sweep(str(PAPER), settings, [0, 1, 2], ["fusion", "priority"], workers=1)
    rows[1] = {**rows[1], **{k: None for k in sw.METRIC_KEYS}, "error": "RuntimeError: boom"}
    sw.write_csv(rows, out)
    with out.open("a") as f:
        f.write("priority,paper.json,random,def")  # the sweep died while writing this row
    r = cli("sweep", "--seeds", "0-2", "--arbitration", "fusion,priority", "--workers", "1", "--out", str(out),
            "--max-time", "20", "--quiet", "--resume")
    assert r.returncode == 0, r.stderr
    assert f"resuming {out}: 5 rows done, 1 episodes to run" in r.stdout
    assert pairs(out) == [(a, str(s)) for a in ("fusion", "priority") for s in range(3)]
    assert all(not row["error"] for row in sw.read_csv(out))

    r = cli("sweep", "--seeds", "0-2", "--scenario", "open", "--out", str(out), *FAST, "--resume")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith(f"error: --resume: {out} holds rows of another sweep "
                               f"(network 'paper.json', scenario 'random'")
    assert len(r.stderr.strip().splitlines()) == 1

    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    r = cli("sweep", "--seeds", "0", "--out", str(other), *FAST, "--resume")
    assert r.returncode == 2 and "not a sweep CSV" in r.stderr and other.read_text() == "a,b\n1,2\n"


@pytest.mark.slow
def test_the_plot_shows_time_collisions_path_length_and_ends():
    rows = sw.sweep(str(PAPER), EpisodeSettings(max_time=30), [0, 1], ["fusion", "priority"], workers=1)
    fig = sw.figure(rows)
    assert sorted(ax.get_ylabel() for ax in fig.axes) == ["collisions", "episodes", "path length (m)",
                                                          "time to goal (s)"]
    collisions = next(ax for ax in fig.axes if ax.get_ylabel() == "collisions")
    assert [c.get_label() for c in collisions.collections] == ["fusion", "priority"]


# --- parallel, Ray, a failing episode --------------------------------------------------------------------


@pytest.mark.slow
def test_parallel_sweep_gives_the_same_rows_as_one_by_one():
    settings = EpisodeSettings(max_time=60)
    parallel = sweep(str(PAPER), settings, [0, 1, 2], ["fusion", "priority"], workers=2)
    serial = [run_one(str(PAPER), {**settings.__dict__, "arbitration": arb}, seed)
              for arb in ("fusion", "priority") for seed in (0, 1, 2)]
    assert parallel == serial


@pytest.mark.slow
def test_ray_backend_gives_the_same_rows_on_a_small_local_ray():
    ray = pytest.importorskip("ray")
    settings = EpisodeSettings(max_time=30)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        on_ray = sweep(str(PAPER), settings, [0, 1], ["fusion"], backend="ray")
    finally:
        ray.shutdown()
    assert on_ray == sweep(str(PAPER), settings, [0, 1], ["fusion"], workers=1)


def test_a_failing_episode_is_reported_with_its_seed_and_the_rest_kept():
    settings = EpisodeSettings(max_time=20)
    rows = sweep(str(PAPER), settings, [0, 1], ["fusion"], workers=1)
    bad = run_one(str(NETWORKS / "compromise.json"), settings.__dict__, 3)
    assert bad["seed"] == 3 and "NetworkMismatch" in bad["error"]
    assert all(r["error"] == "" for r in rows)
