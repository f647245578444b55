"""/guide/: static/docs rendered to HTML (markdown-it-py), offline; every page, link and image resolves."""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urljoin, urlsplit

import pytest
from fastapi.testclient import TestClient

from finegrain.api.app import create_app
from finegrain.api.routes.guide import page_names, page_title
from finegrain.model import NetworkStore, load_network
from finegrain.runtime import Runtime

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "static" / "docs"


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []
        self.images: list[str] = []
        self.title = ""
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        elif tag == "img":
            self.images.append(a.get("src", ""))
        self._in_title = tag == "title"

    def handle_data(self, data):
        if self._in_title:
            self.title += data

    def handle_endtag(self, tag):
        self._in_title = False


@pytest.fixture(scope="module")
def guide(tmp_path_factory):
    rt = Runtime(load_network(ROOT / "networks" / "paper.json"), playing=False,
                 store=NetworkStore(tmp_path_factory.mktemp("saves"))).start()
    try:
        with TestClient(create_app(rt), base_url="http://127.0.0.1") as c:
            yield c
    finally:
        rt.stop()


def _refs(html: str) -> _Refs:
    refs = _Refs()
    refs.feed(html)
    return refs


def test_the_index_lists_every_page(guide):
    r = guide.get("/guide/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    linked = {urlsplit(href).path.removesuffix(".md") for href in _refs(r.text).links}
    assert set(page_names()) - {"index"} <= linked, set(page_names()) - linked
    assert guide.get("/guide", follow_redirects=False).headers["location"] == "/guide/"


def test_the_landing_page_links_the_guide(guide):
    assert 'href="/guide/"' in guide.get("/").text


@pytest.mark.parametrize("name", page_names())
def test_each_page_renders_with_its_title_and_its_links_and_images_resolve(guide, name):
    r = guide.get(f"/guide/{name}")
    assert r.status_code == 200, r.text
    assert guide.get(f"/guide/{name}.md").text == r.text
    refs = _refs(r.text)
    assert refs.title.startswith(page_title((DOCS / f"{name}.md").read_text(), name))
    base = f"http://127.0.0.1/guide/{name}"
    for href in [*refs.links, *refs.images]:
        url = urlsplit(urljoin(base, href))
        if url.netloc != "127.0.0.1":
            continue  # another host: the UI's port, the API's port that `serve` prints
        got = guide.get(url.path)
        assert got.status_code == 200, f"{name}: {href} -> {url.path}: {got.status_code}"
    for src in refs.images:
        got = guide.get(urlsplit(urljoin(base, src)).path)
        assert got.headers["content-type"] == "image/png" and got.content[:8] == b"\x89PNG\r\n\x1a\n", src


def test_markdown_becomes_html(guide):
    html = guide.get("/guide/concepts").text
    assert "<table>" in html and "<h2>Place coding</h2>" in html and "<code>update_on" in html
    assert not re.search(r"^#+ ", html, flags=re.M)


@pytest.mark.parametrize("path", ["/guide/nosuchpage", "/guide/..%2FREADME", "/guide/images/nosuch.png",
                                  "/guide/images/.hidden.png", "/guide/concepts/x.md", "/guide/tutorial/step-1.txt"])
def test_an_unknown_page_or_file_is_404(guide, path):
    r = guide.get(path)
    assert r.status_code == 404, (path, r.status_code)


def test_the_checkpoints_are_served_as_json(guide):
    r = guide.get("/guide/tutorial/step-5.json")
    assert r.status_code == 200 and r.json()["name"] == "tutorial-step-5"
