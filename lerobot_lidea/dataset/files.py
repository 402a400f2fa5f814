"""File-system helpers for atomic, restartable output."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path


def write_json_atomic(path: Path, data: object) -> None:
    """Write JSON through a temporary file and a rename, so a reader never sees a half-written file."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def link_tree(source: Path, target: Path, ignore: tuple[str, ...] = ()) -> None:
    """Copy a directory tree as hard links (plain copies where linking fails, e.g. across file systems)."""

    def link(src: str, dst: str) -> None:
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)

    shutil.copytree(
        source, target, copy_function=link, ignore=shutil.ignore_patterns(*ignore) if ignore else None
    )
