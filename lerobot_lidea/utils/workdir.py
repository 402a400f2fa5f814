"""Work folders that a job may resume and delete only because it created them itself.

A resumable job (``lidea-convert``, ``lidea-sim-demos``, ...) works in ``<root>.shards/`` and deletes it
once ``<root>`` is complete. A folder of that name that the job did not create (the user's own, another
tool's) must never be adopted or deleted: :func:`claim_work_dir` creates the folder atomically together with
a marker file naming its owner, accepts an existing folder only if it carries that owner's marker, and
otherwise raises :class:`WorkFolderError` without touching anything. :func:`remove_work_dir` deletes only
marked folders.
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
import uuid
from pathlib import Path

MARKER_FILE = ".lidea_work_folder.json"


class WorkFolderError(FileExistsError):
    """A folder the job would use as its work folder exists but was not created by this kind of job."""


def _marker(path: Path) -> dict | None:
    try:
        data = json.loads((path / MARKER_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_work_dir(path: Path, owner: str) -> bool:
    """Whether ``path`` is a folder carrying ``owner``'s marker."""
    marker = _marker(Path(path))
    return marker is not None and marker.get("owner") == owner


def claim_work_dir(path: Path, owner: str, purpose: str = "") -> bool:
    """Create ``path`` with ``owner``'s marker, or accept it if it already carries that marker.

    Returns True if the folder was created by this call. Raises :class:`WorkFolderError` (nothing deleted or
    written) if ``path`` exists without ``owner``'s marker. Creation is atomic: the folder appears with its
    marker already inside (concurrent shard jobs of one conversion may claim it at the same time).
    """
    path = Path(path)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        staging = path.with_name(f".{path.name}.{uuid.uuid4().hex}.claim")
        staging.mkdir()
        created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        marker = {"owner": owner, "created": created, "pid": os.getpid()}
        (staging / MARKER_FILE).write_text(json.dumps(marker))
        try:
            os.rename(staging, path)  # fails if path appeared meanwhile and holds anything
            return True
        except OSError:
            shutil.rmtree(staging, ignore_errors=True)
    if not path.is_dir() or not is_work_dir(path, owner):
        marker = _marker(path) if path.is_dir() else None
        whose = f"it belongs to {marker.get('owner')!r}" if marker else f"it has no {MARKER_FILE}"
        raise WorkFolderError(
            f"{path} exists but was not created by {owner}{' as ' + purpose if purpose else ''} ({whose}); "
            "it is left untouched: move it away or choose another --root"
        )
    return False


def remove_work_dir(path: Path, owner: str) -> None:
    """Delete ``path`` if it is ``owner``'s work folder; anything else is left alone. The marker goes last, so
    a deletion interrupted half-way leaves a folder the next run still recognises."""
    path = Path(path)
    if not is_work_dir(path, owner):
        return
    for child in path.iterdir():
        if child.name == MARKER_FILE:
            continue
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()
    (path / MARKER_FILE).unlink()
    path.rmdir()
