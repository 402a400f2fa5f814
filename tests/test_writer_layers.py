"""The shared writer, frame builder and RoI box sit below the simulator and the converters."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lerobot_lidea"
HIGHER = ("sim", "convert", "robot", "policy", "distill", "processors", "benchmark", "cli")


def _imported_packages(folder: str) -> set[str]:
    packages = set()
    for path in (PACKAGE / folder).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else []
            )
            packages |= {n.split(".")[1] for n in names if n.startswith("lerobot_lidea.")}
    return packages


@pytest.mark.parametrize("folder", ["dataset", "geometry"])
def test_lower_layers_import_no_higher_one(folder):
    assert not _imported_packages(folder) & set(HIGHER)


def test_the_simulator_does_not_import_the_converters():
    assert "convert" not in _imported_packages("sim")
