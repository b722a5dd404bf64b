"""configs/defaults.yaml: the shipped file parses; a broken copy is refused with one
message naming the file and the field, and the command line exits 2 without a traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from forceplan.planner.config import ConfigError, configs_dir, load_defaults
from forceplan.planner.errors import ForceplanError
from forceplan.planner.regrasp.types import RegraspOptions


def _copy(tmp_path: Path, edit) -> Path:
    d = tmp_path / "configs"
    shutil.copytree(configs_dir(), d)
    p = d / "defaults.yaml"
    p.write_text(edit(p.read_text()))
    return p


def test_shipped_defaults_parse() -> None:
    d = load_defaults(str(configs_dir() / "defaults.yaml"))
    assert d.regrasp.success_weight >= 0


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda s: s.replace("  success_weight: 0.5", "  success_weight: -1.0"), "success_weight"),
        (lambda s: s.replace("  success_weight: 0.5", "  success_weight: .nan"), "success_weight"),
        (
            lambda s: s.replace("  failure_penalty: 2.0", "  failure_penalty: .inf"),
            "failure_penalty",
        ),
        (lambda s: s.replace("grasps:", "grasps_renamed:", 1), "'grasps'"),
        (
            lambda s: s.replace("  success_weight: 0.5", "  success_weight: 0.5\n  bogus: 1"),
            "bogus",
        ),
        (lambda s: "a: [\n", "not YAML at line"),
        (lambda s: "- just a list\n", "mapping"),
    ],
)
def test_a_broken_copy_is_refused_by_field(tmp_path, edit, field) -> None:
    p = _copy(tmp_path, edit)
    with pytest.raises(ConfigError, match=field) as e:
        load_defaults(str(p))
    assert str(p) in str(e.value)
    assert isinstance(e.value, ForceplanError) and isinstance(e.value, ValueError)


def test_regrasp_options_refuse_a_negative_or_non_finite_weight() -> None:
    with pytest.raises(ValueError, match="regrasp.success_weight"):
        RegraspOptions.defaults(success_weight=-0.5)
    with pytest.raises(ValueError, match="regrasp.both_move_penalty"):
        RegraspOptions.defaults(both_move_penalty=float("inf"))


def test_command_line_reports_a_broken_config_in_one_line(tmp_path) -> None:
    p = _copy(tmp_path, lambda s: s.replace("  success_weight: 0.5", "  success_weight: -1.0"))
    out = tmp_path / "plan.json"
    r = subprocess.run(
        [sys.executable, "-m", "forceplan", "plan", "--no-motion", "--out", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "FORCEPLAN_CONFIGS": str(p.parent)},
        timeout=300,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "success_weight" in lines[0] and str(p) in lines[0]
    assert "Traceback" not in r.stderr and not out.exists()
