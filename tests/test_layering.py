"""The package layout's import rules (docs/design.md "Architecture"): no floor imports upward.

Each package's ``__init__`` docstring states what it may import (a line ``May import: ...``);
this test holds the rules independently and checks both the docstrings and every module's
actual imports (read from the source with :mod:`ast`, so lazy imports inside functions count).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Each package and the project packages it may import (itself always allowed).
ALLOWED = {
    "numerics": set(),
    "sim": {"numerics"},
    "nearlimit": {"numerics"},
    "controllers": {"sim", "nearlimit", "numerics"},
    "identification": {"limit", "sim", "nearlimit", "numerics"},
    "limit": {"sim", "nearlimit", "numerics"},
    "planner_nlp": {"nearlimit", "numerics"},
    "planner_convex": {"nearlimit", "numerics"},
    "planner_qss": {"nearlimit", "numerics"},
    "planner_reactive": {"nearlimit", "numerics"},
    "closed_loop": {"sim", "controllers", "nearlimit", "numerics"},
    "rerun_logging": {"closed_loop", "controllers", "sim", "nearlimit", "numerics"},
    "experiments": "everything",
}
PROJECT = set(ALLOWED)


def imported_packages(module: Path) -> set[str]:
    """Top-level project packages a module imports anywhere in its source."""
    tree = ast.parse(module.read_text(), filename=str(module))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & PROJECT


def stated_rule(package: str) -> str:
    doc = ast.get_docstring(ast.parse((ROOT / package / "__init__.py").read_text())) or ""
    lines = [line for line in doc.splitlines() if line.startswith("May import:")]
    assert lines, f"{package}/__init__.py: its docstring says nothing of what it may import"
    return lines[0]


def test_every_package_of_the_distribution_has_a_rule():
    text = (ROOT / "pyproject.toml").read_text()
    for package in PROJECT:
        assert f'"{package}"' in text, f"{package} is not in pyproject's package list"
    on_disk = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert on_disk == PROJECT, f"packages without a rule: {sorted(on_disk - PROJECT)}"


@pytest.mark.parametrize("package", sorted(PROJECT))
def test_docstring_states_the_rule(package):
    rule = stated_rule(package)
    allowed = ALLOWED[package]
    if allowed == "everything":
        assert "everything" in rule
        return
    stated = {word.strip(" ,.()") for word in rule.removeprefix("May import:").split()}
    assert allowed <= stated, f"{package}: {rule!r} leaves out {allowed - stated}"
    assert not (stated & PROJECT) - allowed, f"{package}: {rule!r} allows more than the layout"


@pytest.mark.parametrize("package", sorted(p for p, a in ALLOWED.items() if a != "everything"))
def test_no_module_imports_above_its_floor(package):
    allowed = ALLOWED[package] | {package}
    breaches = {
        str(module.relative_to(ROOT)): sorted(imported_packages(module) - allowed)
        for module in (ROOT / package).rglob("*.py")
        if imported_packages(module) - allowed
    }
    assert not breaches, f"imports above the floor: {breaches}"


def test_the_rule_checker_sees_a_breach(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from closed_loop.runner import run_closed_loop\n")
    assert imported_packages(module) == {"closed_loop"}


def test_the_planners_default_car_is_the_simulated_car():
    """nearlimit.car's defaults (for planners used alone) are the plant's default car."""
    from closed_loop.car import car_geometry
    from nearlimit.car import CarGeometry
    from sim.vehicle import VehicleParams

    vehicle = VehicleParams()
    assert car_geometry(vehicle) == CarGeometry()
    assert CarGeometry().half_length == vehicle.length / 2
    assert CarGeometry().wheelbase == vehicle.cg_to_front + vehicle.cg_to_rear
