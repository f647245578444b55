"""The package as pip installs it: every subpackage listed, static/ and networks/ inside, serve from anywhere."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
import urllib.request
from pathlib import Path

import pytest

from finegrain.bench.clients import free_port
from tests.waiting import answers, until

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_lists_every_package_of_finegrain():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(ROOT / "app").parts) for p in (ROOT / "app").rglob("__init__.py")}
    listed = set(config["packages"])
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
    assert config["package-dir"][""] == "app"  # app/ is the source root: no top-level `app` is installed
    assert all(not p.startswith("app") for p in listed)
    for package, folder in config["package-dir"].items():
        assert (package in listed or package == "") and (ROOT / folder).is_dir()


def _get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status, r.read()


@pytest.mark.slow
def test_a_wheel_installed_elsewhere_serves_the_page_the_docs_and_the_default_network(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(tmp_path / "whl")],
                   check=True, cwd=tmp_path)
    wheel = next((tmp_path / "whl").glob("finegrain-*.whl"))
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True)
    assert (target / "finegrain" / "_data" / "networks" / "paper.json").is_file()
    docs = target / "finegrain" / "_data" / "static" / "docs"
    assert {p.name for p in (ROOT / "static" / "docs").rglob("*") if p.is_file()} <= {
        p.name for p in docs.rglob("*") if p.is_file()}  # the guide's pages, images and checkpoints
    env = {**os.environ, "PYTHONPATH": str(target), "XDG_DATA_HOME": str(tmp_path / "data")}
    assert not (target / "app").exists()
    # The README's one-liner, from /, on the installed package (not the checkout).
    one_liner = ("import importlib.util, finegrain as fg;"
                 "print(fg.__file__, fg.__version__, importlib.util.find_spec('app'));"
                 "env, ctl = fg.network_episode(fg.load_network(fg.shipped_network('paper')), fg.EpisodeSettings());"
                 "print(fg.run_episode(env, ctl, 3))")
    r = subprocess.run([sys.executable, "-c", one_liner], cwd="/", env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    where, version, app_spec = r.stdout.splitlines()[0].split()
    assert where.startswith(str(target)) and version == wheel.name.split("-")[1] and app_spec == "None"
    assert "'reached_goal': True" in r.stdout
    port, ui_port = free_port(), free_port()
    # From /: nothing of the checkout is on the path or in the current folder.
    proc = subprocess.Popen([str(target / "bin" / "finegrain"), "serve", "--port", str(port), "--viser-port",
                             str(ui_port)], cwd="/", env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        base = f"http://127.0.0.1:{port}"
        until(lambda: answers(lambda: _get(base + "/")) or proc.poll() is not None, 60, poll=0.3)
        assert proc.poll() is None and answers(lambda: _get(base + "/")), proc.stdout.read().decode()
        status, page = _get(base + "/")
        assert status == 200 and b"finegrain" in page.lower()
        assert _get(base + "/docs")[0] == 200
        assert b"<h1>Concepts</h1>" in _get(base + "/guide/concepts")[1]
        network = json.loads(_get(base + "/api/network")[1])
        shipped = json.loads((ROOT / "networks" / "paper.json").read_text())
        assert network == shipped
    finally:
        proc.terminate()
        out = proc.communicate(timeout=10)[0].decode()
    # With no ./networks, saves and autosaves go to the user's data folder, not into site-packages.
    assert str(tmp_path / "data" / "finegrain" / "networks" / "autosave" / "paper.json") in out, out
