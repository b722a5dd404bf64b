"""The dispatcher: results as tasks finish, resume, a dead worker's task retried once, and a
real local Ray cluster (``ray start --head`` on 127.0.0.1) giving the records of ``--jobs 1``."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from forceplan.cli import main
from forceplan.planner.dispatch import DispatchOptions, TaskFailure, read_results, run_tasks

BENCH = [
    "bench", "regrasps", "--tasks", "2", "--samples", "100",
    "--categories", "tick-drilling", "--no-density-check",
]  # fmt: skip


def _die_once(item: tuple[str, int, str]) -> int:
    """A task that kills its own worker: ``once`` the first time (a marker file says so),
    ``always`` every time; otherwise (or after) returns the value."""
    marker, value, how = item
    if how == "always" or (how == "once" and not os.path.exists(marker)):
        Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return value * 10


def _records(path: Path) -> list[dict]:
    """The records of a results.json without their timings."""
    return [{k: v for k, v in r.items() if k != "timing_s"} for r in json.loads(path.read_text())]


def _check_retry(tmp_path: Path, options: DispatchOptions) -> None:
    work = [
        (str(tmp_path / "m0"), 1, "never"),
        (str(tmp_path / "m1"), 2, "once"),
        (str(tmp_path / "m2"), 3, "always"),
    ]
    res_path = tmp_path / "results.jsonl"
    out = run_tasks(work, _die_once, ["a", "b", "c"], options, res_path, {"t": 1})
    assert out[:2] == [10, 20]
    assert isinstance(out[2], TaskFailure) and out[2].attempts == 2
    assert "worker died" in out[2].reason
    meta, lines, _ = read_results(res_path)
    assert meta == {"t": 1}
    assert lines["b"]["attempts"] == 2 and lines["b"]["ok"]
    assert not lines["c"]["ok"] and "worker died" in lines["c"]["reason"]


def test_local_processes_retry_a_dead_worker_once(tmp_path) -> None:
    _check_retry(tmp_path, DispatchOptions(jobs=2, progress=False))


def test_results_grow_and_resume_skips_what_is_done(tmp_path, capsys) -> None:
    """A torn last line (a crash mid-write) is dropped; --resume plans only the rest and gives
    the records of one whole run; another run's file is refused."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*BENCH, "--out", str(a)]) == 0
    jl = (a / "results.jsonl").read_text().splitlines(keepends=True)
    assert len(jl) == 3 and json.loads(jl[0])["run"]["command"] == "bench regrasps"
    b.mkdir()
    (b / "results.jsonl").write_text(jl[0] + jl[1] + jl[2][: len(jl[2]) // 2])
    assert main([*BENCH, "--resume", "--out", str(b)]) == 0
    assert _records(b / "results.json") == _records(a / "results.json")
    lines = (b / "results.jsonl").read_text().splitlines()
    assert len(lines) == 3 and json.loads(lines[1]) == json.loads(jl[1])  # task 0 not re-run
    capsys.readouterr()
    assert main([*BENCH, "--seed", "3", "--resume", "--out", str(b)]) == 2
    assert "--resume" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop_cluster(temp_dir: str) -> None:
    """Kill the processes of this cluster only: those whose command line names its temp dir."""
    for _ in range(3):
        pids = []
        for d in os.listdir("/proc"):
            if not d.isdigit() or int(d) == os.getpid():
                continue
            try:
                cmd = Path(f"/proc/{d}/cmdline").read_bytes()
            except OSError:
                continue
            if temp_dir.encode() in cmd:
                pids.append(int(d))
        if not pids:
            return
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.5)


@pytest.fixture
def ray_cluster(request, monkeypatch):
    """``ray start --head --num-cpus 2`` on 127.0.0.1 and a free port, in a temp dir;
    stopped in a finalizer, whatever the test did. Yields its address.

    The cluster uses Ray's token authentication (``RAY_AUTH_MODE=token``, which recent
    Ray releases require for ``ray start``; older ones ignore the variables) with a fresh
    token that the test's clients inherit from the environment."""
    pytest.importorskip("ray")
    temp_dir = tempfile.mkdtemp(prefix="fpray", dir="/tmp")  # short: Unix socket paths

    def stop() -> None:
        _stop_cluster(temp_dir)
        shutil.rmtree(temp_dir, ignore_errors=True)

    request.addfinalizer(stop)
    port = _free_port()
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "OMP_NUM_THREADS": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--num-cpus", "2",
         "--node-ip-address", "127.0.0.1", "--port", str(port), "--temp-dir", temp_dir,
         "--include-dashboard", "false", "--disable-usage-stats"],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return f"127.0.0.1:{port}"


@pytest.mark.slow
def test_ray_cluster_gives_the_records_of_one_job_and_retries_a_dead_worker(
    ray_cluster, tmp_path
) -> None:
    one, rayd = tmp_path / "one", tmp_path / "ray"
    assert main([*BENCH, "--out", str(one)]) == 0
    r = subprocess.run(
        [sys.executable, "-m", "forceplan", *BENCH, "--backend", "ray",
         "--ray-address", ray_cluster, "--out", str(rayd)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    assert _records(rayd / "results.json") == _records(one / "results.json")
    # a worker killed mid-task: retried once, then recorded failed with the reason
    import ray

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        _check_retry(tmp_path, DispatchOptions(backend="ray", address=ray_cluster, progress=False))
    finally:
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def test_the_fork_servers_preloads_exist() -> None:
    """The fork server ignores a preload that fails to import: each must import."""
    import importlib

    from forceplan.planner.dispatch import FORKSERVER_PRELOAD

    assert "toppra" in FORKSERVER_PRELOAD
    for name in FORKSERVER_PRELOAD:
        importlib.import_module(name)
