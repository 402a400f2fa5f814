"""Resumable stages and console-script calls, shared by ``lidea-demo`` and ``lidea-benchmark``.

A finished stage leaves ``<markers>/<name>.done`` (its wall time in seconds); running it again is a no-op. An
unfinished stage first removes the outputs it owns (a previous, interrupted attempt's partial output), so
nothing half-written is ever reused.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

LOG_TAIL_LINES = 25


def script_path(name: str) -> str:
    """This interpreter's environment's console script ``name`` (even if it is not on PATH), else ``name``."""
    script = Path(sys.executable).with_name(name)
    return str(script) if script.exists() else name


def console_script(argv: list[str]) -> list[str]:
    """Run a console script from this interpreter's environment, even if it is not on PATH."""
    return [script_path(argv[0]), *argv[1:]]


def run_console_script(argv: list[str], log_path: Path) -> None:
    """Run ``argv`` with stdout and stderr appended to ``log_path``; a RuntimeError with the log's tail if it
    fails."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
        log.write(f"$ {' '.join(argv)}\n")
        log.flush()
        result = subprocess.run(console_script(argv), stdout=log, stderr=subprocess.STDOUT)
    if result.returncode != 0:
        tail = "\n".join(log_path.read_text(errors="replace").splitlines()[-LOG_TAIL_LINES:])
        raise RuntimeError(f"`{' '.join(argv)}` failed (exit {result.returncode}); see {log_path}:\n{tail}")


def remove_outputs(outputs: list[Path]) -> None:
    for path in outputs:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def run_stage(name: str, action: Callable[[], object], outputs: list[Path], markers: Path) -> bool:
    """Run ``action`` unless stage ``name`` finished earlier; True if it ran now."""
    marker = markers / f"{name}.done"
    if marker.exists():
        tqdm.write(f"[{name}] done earlier, skipped")
        return False
    remove_outputs(outputs)  # partial output of an interrupted run
    start = time.monotonic()
    action()
    markers.mkdir(parents=True, exist_ok=True)
    marker.write_text(f"{time.monotonic() - start:.1f} s\n")
    tqdm.write(f"[{name}] {time.monotonic() - start:.0f} s")
    return True


def stage_seconds(name: str, markers: Path) -> float | None:
    """Wall time (s) a finished stage took, None if it has not finished."""
    marker = markers / f"{name}.done"
    return float(marker.read_text().split()[0]) if marker.is_file() else None


def merge_datasets(roots: list[Path], merged: Path) -> None:
    """LeRobot's ``aggregate_datasets`` of local datasets (repo ids ``local/<folder name>``) into ``merged``,
    written under a temporary name and renamed when complete."""
    from lerobot.datasets.aggregate import aggregate_datasets

    tmp = merged.with_name(merged.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    aggregate_datasets([f"local/{r.name}" for r in roots], f"local/{merged.name}", roots=roots, aggr_root=tmp)
    tmp.rename(merged)
