"""The installed package: one top-level name, every package folder in the wheel, data found."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import gymnasium

import forceplan
from forceplan.planner.config import configs_dir
from forceplan.policies.proposer import DEFAULT_CHECKPOINT, OFFLINE_CHECKPOINT

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
MAPPED = PROJECT["tool"]["setuptools"]["package-dir"]


def _folder_packages() -> set[str]:
    """Every package folder of the repository, by the import name it installs under."""
    out = set()
    for name, folder in MAPPED.items():
        base = ROOT / folder
        out.add(name)
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base)
            if rel.parts:
                out.add(".".join((name, *rel.parts)))
    return out


def test_every_package_folder_is_in_the_wheel_and_only_forceplan_is_top_level():
    listed = set(PROJECT["tool"]["setuptools"]["packages"])
    data_only = {"forceplan.configs.tasks", "forceplan.policies.checkpoints"}
    assert listed == _folder_packages() | data_only
    assert {p.split(".")[0] for p in listed} == {"forceplan"}


def test_no_module_imports_the_old_top_level_names():
    pat = re.compile(r"^\s*(from|import)\s+(planner|envs|policies|training)\b", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for folder in (
            "forceplan",
            "planner",
            "envs",
            "policies",
            "training",
            "tests",
            "benchmarks",
            "scripts",
        )
        for p in (ROOT / folder).rglob("*.py")
        if pat.search(p.read_text())
    ]
    assert offenders == []


def test_import_forceplan_registers_the_environment():
    assert "forceplan/BaxterForceSequence-v0" in gymnasium.registry
    assert forceplan.__version__


def test_package_data_is_found_through_the_package():
    assert (configs_dir() / "defaults.yaml").is_file()
    assert (configs_dir() / "tasks" / "drilling-cutting.yaml").is_file()
    assert DEFAULT_CHECKPOINT.is_file() and OFFLINE_CHECKPOINT.is_file()
    data = PROJECT["tool"]["setuptools"]["package-data"]
    assert "*.zip" in data["forceplan.policies.checkpoints"]
    assert (ROOT / "planner" / "py.typed").is_file()
