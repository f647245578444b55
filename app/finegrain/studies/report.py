"""A study as its users read it (``study show --json``, ``GET /api/studies/{id}``, the UI's table)."""

from __future__ import annotations

from typing import Any

from .stats import summarize
from .store import Store

# The row fields of the contract (``GET /api/studies/{id}/rows``), in order.
ROW_FIELDS = ("row", "network", "version", "arbitration", "scenario", "difficulty", "seed", "reached_goal",
              "collisions", "time_s", "path_length_m", "end", "stuck_reason", "longest_standstill_s",
              "failure_tick")


def study_json(store: Store, study_id: str) -> dict[str, Any]:
    """``{"id", "name", "status", "done", "total", "error", "cells", "paired"}`` of the study."""
    rec = store.study(study_id)
    summary = summarize(store.rows(rec["id"]))
    return {"id": rec["id"], "name": rec["name"], "status": rec["status"], "done": rec["done"],
            "total": rec["total"], "error": rec["error"], "cells": summary["cells"], "paired": summary["paired"]}


def row_json(row: dict[str, Any]) -> dict[str, Any]:
    """A row's contract fields, and the rest of what replays it (settings, package version, every metric)."""
    return {**{k: row.get(k) for k in ROW_FIELDS}, "faults": row.get("faults", ""), "error": row.get("error", ""),
            "settings": row.get("settings"), "package_version": row.get("package_version"),
            "metrics": row.get("metrics", {})}
