"""The guide: the Markdown pages of static/docs/ rendered to HTML at /guide/ (offline, with markdown-it-py).

The index is index.md; each page is /guide/NAME (or /guide/NAME.md, as the pages link each other so that
GitHub shows them too); images and checkpoint networks beside the pages are served as they are. Relative links
work unchanged because a page's URL sits where its file does. Not part of the OpenAPI schema: pages, not API.
"""

from __future__ import annotations

import html
import re
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse
from markdown_it import MarkdownIt
from starlette.exceptions import HTTPException as StarletteHTTPException

from finegrain.resources import static_dir

router = APIRouter(tags=["guide"])

STYLE = """
body { font: 16px/1.55 system-ui, sans-serif; max-width: 52rem; margin: 2rem auto; padding: 0 1rem; color: #222; }
a { color: #0b5cad; } nav { margin-bottom: 1.5rem; font-size: .95rem; }
code { background: #f3f3f3; padding: 0 .2rem; font-size: .92em; }
pre { background: #f6f6f6; padding: .75rem; overflow-x: auto; } pre code { background: none; padding: 0; }
table { border-collapse: collapse; margin: 1rem 0; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: .25rem .5rem; vertical-align: top; font-size: .92rem; }
img { max-width: 100%; border: 1px solid #ddd; }
"""

PAGE = """<!doctype html>
<html lang="en">
<head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title} - finegrain guide</title><style>{style}</style></head>
<body><nav><a href="/guide/">Guide</a> &middot; <a href="/">finegrain</a> &middot; <a href="/docs">REST API</a></nav>
{body}
</body></html>
"""

FILES = {".png": "image/png", ".jpg": "image/jpeg", ".svg": "image/svg+xml", ".json": "application/json"}
NAME = re.compile(r"^[a-z0-9][a-z0-9_-]*$")


def docs_dir() -> Path:
    return static_dir() / "docs"


def page_names() -> list[str]:
    """The guide's pages: every static/docs/NAME.md, sorted."""
    return sorted(p.stem for p in docs_dir().glob("*.md"))


def page_title(text: str, name: str) -> str:
    """A page's first ``# `` heading, else its name."""
    m = re.search(r"^# (.+)$", text, flags=re.M)
    return m.group(1).strip().replace("`", "") if m else name


@lru_cache(maxsize=64)
def _render(name: str, mtime_ns: int) -> str:
    text = (docs_dir() / f"{name}.md").read_text(encoding="utf-8")
    body = MarkdownIt("commonmark", {"html": True}).enable("table").enable("strikethrough").render(text)
    return PAGE.format(title=html.escape(page_title(text, name)), style=STYLE, body=body)


def render_page(name: str) -> str:
    """The HTML of static/docs/NAME.md; 404 for a name that is no page."""
    stem = name[:-3] if name.endswith(".md") else name
    path = docs_dir() / f"{stem}.md"
    if not NAME.match(stem) or not path.is_file():
        raise StarletteHTTPException(status_code=404, detail=f"guide: no page {name!r}; pages: "
                                                              f"{', '.join(page_names())}")
    return _render(stem, path.stat().st_mtime_ns)


@router.get("/guide", include_in_schema=False, response_class=RedirectResponse)
def guide_slash() -> RedirectResponse:
    """/guide -> /guide/, so that the index's relative links resolve below /guide/."""
    return RedirectResponse("/guide/", status_code=308)


@router.get("/guide/", include_in_schema=False, response_class=HTMLResponse)
def guide_index() -> HTMLResponse:
    """The guide's index (static/docs/index.md)."""
    return HTMLResponse(render_page("index"))


@router.get("/guide/{name}", include_in_schema=False, response_class=HTMLResponse)
def guide_page(name: str) -> HTMLResponse:
    """One page of the guide, rendered."""
    return HTMLResponse(render_page(name))


@router.get("/guide/{folder}/{name}", include_in_schema=False, response_class=FileResponse)
def guide_file(folder: str, name: str) -> FileResponse:
    """A file beside the pages (images/NAME.png, tutorial/step-N.json), as it is."""
    path = docs_dir() / folder / name
    kind = FILES.get(Path(name).suffix)
    if not (NAME.match(folder) and re.match(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", name) and kind and path.is_file()):
        raise StarletteHTTPException(status_code=404, detail=f"guide: no file {folder}/{name}")
    return FileResponse(path, media_type=kind)
