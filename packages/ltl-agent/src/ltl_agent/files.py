"""Output paths: refuse one that cannot be written before spending minutes on what goes in it."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .errors import LtlAgentError


def check_writable(path: Path) -> None:
    """:class:`LtlAgentError` unless ``path`` can be created (or replaced) as a file."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise LtlAgentError(f"{path} is a directory; give a file name")
    if not parent.is_dir():
        raise LtlAgentError(f"cannot write {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise LtlAgentError(f"cannot write {path}: the directory {parent} is not writable")


def _settings(payload: dict[str, Any]) -> dict[str, Any]:
    """What an ``eval`` results file evaluated: corpus file, seeds, formulas per split, views and
    maps (the keys :func:`check_default_results` compares)."""
    results = payload["results"]
    formulas: dict[str, int] = {}
    for r in results:
        formulas[r["split"]] = int(r["formulas"])
    return {"corpus": Path(payload["corpus"]).name,
            "seeds": sorted({int(r["seed"]) for r in results}), "formulas": formulas,
            "views": int(payload.get("views", 1)), "maps": payload.get("maps", "novel")}


def check_default_results(path: Path, settings: dict[str, Any]) -> None:
    """:class:`LtlAgentError` if ``path`` (a run's own ``eval.json``, written when no
    ``--json-out`` is given) holds an evaluation that the one about to replace it does not cover:
    another corpus file, view count or kind of maps, or a seed, split or formula it leaves out.

    Why: the run's ``eval.json`` is what results tables read; a quick diagnostic (one seed, 8
    views, training maps, another corpus) must not silently replace the full evaluation. The
    same evaluation again (after more training, say), or a fuller one, may replace it.
    """
    path = Path(path)
    if not path.exists():
        return
    try:
        old = _settings(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise LtlAgentError(f"{path} exists but is not an evaluation this command can read "
                            f"({exc}); give --json-out, or move it away") from None
    differ = [f"{k} {old[k]} -> {settings[k]}" for k in ("corpus", "views", "maps")
              if old[k] != settings[k]]
    if set(old["seeds"]) - set(settings["seeds"]):
        differ.append(f"seeds {old['seeds']} -> {settings['seeds']}")
    new = settings["formulas"]
    if any(new.get(split, 0) < n for split, n in old["formulas"].items()):
        differ.append(f"formulas {old['formulas']} -> {new}")
    if differ:
        raise LtlAgentError(f"{path} holds an evaluation this one does not cover ("
                            + "; ".join(differ) + "); give --json-out to write this one "
                            "elsewhere, or move that file away")
