"""Finished generation tasks on disk (``OUTPUT.parts/``): what ``make --resume`` continues from.

One JSON file per finished task, written atomically, plus a manifest with the run's options
fingerprint, so a folder from other options is never mixed into a run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pyarrow as pa

from .config import GenerationConfig
from .corpus import SCHEMA
from .errors import LtlDatagenError
from .files import atomic_write_text


class ShardStore:
    """Finished tasks on disk, so an interrupted run resumes where it stopped.

    The folder is created only once the run's options have been checked and its workers are up
    (see :func:`make_corpus`), so a command that fails at the start leaves nothing behind that
    would block the next one.
    """

    def __init__(self, root: Path, config: GenerationConfig, resume: bool) -> None:
        self.root = root
        manifest = root / "manifest.json"
        if root.exists():
            if not resume:
                raise LtlDatagenError(
                    f"{root} holds an earlier, unfinished run; pass --resume to continue it or "
                    "delete the folder to start over"
                )
            try:
                old = json.loads(manifest.read_text())
            except (OSError, json.JSONDecodeError):
                raise LtlDatagenError(f"{root}: missing or unreadable manifest.json") from None
            if not isinstance(old, dict) or old.get("fingerprint") != config.fingerprint():
                raise LtlDatagenError(
                    f"{root} was written with other options than this run; rerun with the "
                    "original options or delete the folder"
                )
        else:
            try:
                root.mkdir(parents=True)
                atomic_write_text(
                    manifest,
                    json.dumps(
                        {"fingerprint": config.fingerprint(), "config": config.to_dict()}, indent=1
                    ),
                )
            except OSError as exc:
                shutil.rmtree(root, ignore_errors=True)
                raise LtlDatagenError(
                    f"cannot create the shard folder {root}: {exc.strerror or exc}"
                ) from None

    def path(self, split: str, task: int) -> Path:
        return self.root / f"{split}-{task:06d}.json"

    def load(self, split: str, task: int) -> dict | None:
        """A finished task, or None if it must be (re)computed.

        A shard that does not decode, or decodes to something other than a task result of this
        task (hand-edited, or from a foreign tool), is recomputed: tasks are deterministic, so
        this gives exactly what the shard should have held.
        """
        p = self.path(split, task)
        if not p.exists():
            return None
        try:
            result = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        return result if _is_task_result(result, task) else None

    def save(self, split: str, result: dict) -> None:
        atomic_write_text(self.path(split, result["task"]), json.dumps(result))

    def discard_if_empty(self) -> None:
        """Remove the folder if no task has finished: there is nothing in it to resume."""
        if self.root.is_dir() and not any(self.root.glob("*-[0-9]*.json")):
            shutil.rmtree(self.root, ignore_errors=True)


#: Keys and types of the parts of a task result (what :func:`run_task` returns).
_RESULT_PARTS = {"task": int, "items": list, "stats": dict, "timing": dict}
_ITEM_SCHEMA = pa.schema(
    [f for f in SCHEMA if f.name not in ("id", "split", "pair_id", "mutant", "source_id")]
)


def _is_task_result(result: Any, task: int) -> bool:
    """Whether a decoded shard has the shape of task ``task``'s result, rows in the schema."""
    if not isinstance(result, dict) or result.keys() != _RESULT_PARTS.keys():
        return False
    if any(not isinstance(result[k], t) for k, t in _RESULT_PARTS.items()):
        return False
    items = result["items"]
    if result["task"] != task or any(
        not isinstance(i, dict) or i.keys() != set(_ITEM_SCHEMA.names) for i in items
    ):
        return False
    if not all(isinstance(v, (int, float)) for v in (*result["stats"].values(),
                                                       *result["timing"].values())):
        return False
    try:
        pa.Table.from_pylist(items, schema=_ITEM_SCHEMA)
    except (pa.ArrowException, TypeError, ValueError):
        return False
    return True
