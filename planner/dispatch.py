"""Run independent planning tasks in this process, in local processes or on a Ray cluster.

One entry point, :func:`run_tasks`: every task is a picklable work item planned by a
module-level function from its own seed, so a task's result does not depend on where or
when it runs. Results are appended to a JSON-lines file as tasks finish (one ``write`` per
line, so a crash never leaves a torn line that is not recognised as such); ``resume`` reuses
the tasks already done; a worker that dies (killed process, lost node) has its task retried
once, then recorded as failed with the reason.

Ray (the ``ray`` extra) is imported only when ``backend="ray"`` is asked for.

Results file (``results.jsonl``), one JSON object per line:

- first line ``{"run": META}``: what the run computes (command, seed, ...); ``resume``
  refuses a file written for another ``META``;
- then one line per finished task ``{"key": KEY, "ok": true, "result": RESULT,
  "attempts": N}`` or ``{"key": KEY, "ok": false, "reason": TEXT, "attempts": N}`` (the
  task could not be run: its worker died twice, or the task function raised).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)

BACKENDS = ("local", "ray")
#: Environment for workers: our matrices are small, BLAS threads only oversubscribe.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Modules the fork server imports once, so that a fresh process per task does not pay for
#: them: the planner with motion, its time parameterisation and verifier, and TOPP-RA
#: (whose import, matplotlib's included, took about 0.5 s of every task's time).
FORKSERVER_PRELOAD = (
    "forceplan.planner.regrasp.outer",
    "forceplan.planner.regrasp.timing",
    "forceplan.planner.regrasp.verify",
    "toppra",
)
#: Seconds to wait for a cluster's address to answer before giving up.
CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class DispatchOptions:
    """Where and how to run the tasks.

    Attributes:
        jobs: Local processes (``backend="local"``; 1: in this process), or the CPUs of the
            local Ray instance started when ``backend="ray"`` and no ``address``.
        backend: ``local`` or ``ray``.
        address: Ray cluster to connect to (``host:port``, ``ray://host:port`` or ``auto``);
            None: start a local Ray instance and shut it down at the end.
        resume: Reuse the tasks already in the results file (it must be of the same run).
        retries: Times a task whose worker died is run again before it is recorded failed.
        progress: Show a progress bar (tqdm) counting finished tasks.
    """

    jobs: int = 1
    backend: str = "local"
    address: str | None = None
    resume: bool = False
    retries: int = 1
    progress: bool = True


@dataclass(frozen=True)
class TaskFailure:
    """A task that could not be run (its worker died ``attempts`` times, or it raised)."""

    key: str
    reason: str
    attempts: int


def add_dispatch_arguments(p: argparse.ArgumentParser, jobs: bool = True) -> None:
    """Add ``[--jobs N] [--backend local|ray] [--ray-address ADDR] [--resume]`` to ``p``."""
    from forceplan.planner.argtypes import positive_int

    if jobs:
        p.add_argument(
            "--jobs",
            type=positive_int,
            default=1,
            help="local processes (default 1: in this process); with --backend ray and no "
            "--ray-address, the CPUs of the local Ray instance",
        )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local processes (default) or Ray (pip install 'forceplan[ray]')",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="Ray cluster to connect to (host:port, ray://host:port, auto); default: start a "
        "local Ray instance",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip the tasks already in DIR/results.jsonl (written by the same command)",
    )


def options_from_args(args: argparse.Namespace) -> DispatchOptions:
    """The :class:`DispatchOptions` of parsed arguments, checked (ForceplanError naming the
    option when they do not fit together)."""
    backend = getattr(args, "backend", "local")
    address = getattr(args, "ray_address", None)
    if address is not None and backend != "ray":
        raise ForceplanError("--ray-address needs --backend ray")
    if address is not None:
        check_address(address)
    return DispatchOptions(
        jobs=int(getattr(args, "jobs", 1) or 1),
        backend=backend,
        address=address,
        resume=bool(getattr(args, "resume", False)),
        progress=True,
    )


def check_address(address: str) -> None:
    """Refuse a malformed Ray address, or one where nothing answers within
    :data:`CONNECT_TIMEOUT_S` (ForceplanError naming ``--ray-address``)."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ForceplanError(
            f"--ray-address {address[:100]!r}: expected host:port, ray://host:port or auto"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as e:
        why = e.strerror or type(e).__name__
        raise ForceplanError(
            f"--ray-address {address}: no Ray cluster answers there ({why})"
        ) from None


def require_ray() -> Any:
    """The ``ray`` module, or ForceplanError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ForceplanError(
            "--backend ray: the ray package is not installed (pip install 'forceplan[ray]')"
        ) from None
    return ray


# --- the results file ------------------------------------------------------------------------


def _jsonable(x: Any) -> Any:
    """numpy scalars and arrays as plain JSON values."""
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def _append_line(fd: int, obj: dict[str, Any]) -> None:
    """Append one JSON line with a single ``write`` and sync it."""
    data = (json.dumps(obj, separators=(",", ":"), default=_jsonable) + "\n").encode()
    n = os.write(fd, data)
    if n != len(data):  # pragma: no cover - a full disk
        raise OSError(f"short write to the results file ({n} of {len(data)} bytes)")
    os.fsync(fd)


def read_results(path: Path) -> tuple[dict[str, Any] | None, dict[str, dict[str, Any]], int]:
    """Parse a results file: (run meta, finished lines by key, bytes of whole lines).

    A last line cut short by a crash (no newline, or not JSON) is not counted; the byte
    count says where the whole lines end.
    """
    meta: dict[str, Any] | None = None
    done: dict[str, dict[str, Any]] = {}
    good = 0
    with open(path, "rb") as f:
        for raw in f:
            if not raw.endswith(b"\n"):
                break
            try:
                obj = json.loads(raw)
            except ValueError:
                break
            if not isinstance(obj, dict):
                break
            if "run" in obj and meta is None:
                meta = obj["run"]
            elif "key" in obj:
                done[str(obj["key"])] = obj
            good += len(raw)
    return meta, done, good


def _open_results(
    path: Path, meta: dict[str, Any], resume: bool
) -> tuple[int, dict[str, dict[str, Any]]]:
    """Open the results file for appending; with ``resume`` return the lines already done."""
    done: dict[str, dict[str, Any]] = {}
    if resume and path.exists():
        old, lines, good = read_results(path)
        if old is not None and old != meta:
            diff = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
            raise ForceplanError(
                f"--resume: {path} was written by another run (differs in {', '.join(diff)}); "
                "rerun with the same options or another --out"
            )
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        os.truncate(path, good)  # a torn last line
        if old is None:
            _append_line(fd, {"run": meta})
        done = {k: v for k, v in lines.items() if v.get("ok")}
        return fd, done
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.new")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o666)
    _append_line(fd, {"run": meta})
    os.replace(tmp, path)
    return fd, done


# --- running ---------------------------------------------------------------------------------


def worker_pid(item: Any) -> int:
    """The id of the process that runs a task (a probe of where tasks run)."""
    return os.getpid()


def _call(fn: Callable[[Any], Any], item: Any) -> tuple[bool, Any]:
    """Run ``fn(item)`` in a worker: (True, result) or (False, the exception as text)."""
    try:
        return True, fn(item)
    except Exception as e:  # noqa: BLE001 - recorded as the task's failure
        return False, f"{type(e).__name__}: {e}"


def run_tasks(
    work: Sequence[Any],
    fn: Callable[[Any], Any],
    keys: Sequence[str],
    options: DispatchOptions = DispatchOptions(),
    results_path: Path | None = None,
    meta: dict[str, Any] | None = None,
    fresh_process: bool = False,
    desc: str = "tasks",
    on_result: Callable[[int, Any], Any] | None = None,
) -> list[Any]:
    """Run ``fn`` on every work item; return the results in the order of ``work``.

    Args:
        work: Picklable work items; each carries its own seed.
        fn: Module-level function of one work item; its result must be JSON-serialisable.
        keys: One unique string per work item (how the results file names it).
        options: Backend, processes, address, resume.
        results_path: JSON-lines results file, appended to as tasks finish (None: none).
        meta: What the run computes (the results file's first line; checked on resume).
        fresh_process: Run each task in a process of its own (OMPL is seeded once per
            process: tasks that plan with motion depend only on their seed so). The local
            backend then spawns one process per task even with ``jobs=1``.
        desc: Progress bar label.
        on_result: Called in this process as task ``i`` finishes, ``on_result(i, result)``;
            what it returns is recorded instead (e.g. it writes a plan file and returns the
            plan's record).

    Returns:
        Per work item: ``fn``'s result, or a :class:`TaskFailure`.

    Raises:
        ForceplanError: The backend cannot be reached, or ``resume`` finds another run's file.
    """
    if len(set(keys)) != len(keys) or len(keys) != len(work):
        raise ValueError("run_tasks: one unique key per work item")
    if options.backend not in BACKENDS:
        raise ForceplanError(f"--backend {options.backend!r}: one of {', '.join(BACKENDS)}")
    ray = require_ray() if options.backend == "ray" else None
    if options.address is not None:
        check_address(options.address)
    meta = dict(meta or {})
    fd, done = _open_results(results_path, meta, options.resume) if results_path else (None, {})
    out: list[Any] = [None] * len(work)
    todo = []
    for i, k in enumerate(keys):
        if k in done:
            out[i] = done[k]["result"]
        else:
            todo.append(i)
    if done:
        log.info("%s: %d of %d tasks already done", desc, len(work) - len(todo), len(work))
    bar = None
    if options.progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(work),
            initial=len(work) - len(todo),
            desc=desc,
            unit="task",
            dynamic_ncols=True,
        )

    def finish(i: int, ok: bool, value: Any, attempts: int) -> None:
        if ok and on_result is not None:
            value = on_result(i, value)
        if ok:
            out[i] = value
            line = {"key": keys[i], "ok": True, "result": value, "attempts": attempts}
        else:
            out[i] = TaskFailure(keys[i], str(value), attempts)
            line = {"key": keys[i], "ok": False, "reason": str(value), "attempts": attempts}
            log.warning("%s: task %s failed: %s", desc, keys[i], value)
        if fd is not None:
            _append_line(fd, line)
        if bar is not None:
            bar.update()

    try:
        if not todo:
            pass
        elif ray is not None:
            _run_ray(ray, work, fn, todo, options, fresh_process, finish)
        elif options.jobs <= 1 and not fresh_process:
            for i in todo:
                ok, value = _call(fn, work[i])
                finish(i, ok, value, 1)
        else:
            _run_local(work, fn, todo, options, fresh_process, finish)
    finally:
        if bar is not None:
            bar.close()
        if fd is not None:
            os.close(fd)
    return out


def _run_local(
    work: Sequence[Any],
    fn: Callable[[Any], Any],
    todo: list[int],
    options: DispatchOptions,
    fresh_process: bool,
    finish: Callable[[int, bool, Any, int], None],
) -> None:
    """``jobs`` local processes; a pool broken by a dead worker is rebuilt and the tasks it
    was running are retried (each at most ``options.retries`` times)."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    kw: dict[str, Any] = {"max_workers": max(1, options.jobs)}
    if fresh_process:
        # a fresh interpreter per task (OMPL unseeded), forked from a server that has the
        # planner imported already
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(list(FORKSERVER_PRELOAD))
        kw.update(mp_context=ctx, max_tasks_per_child=1)
    else:
        kw.update(mp_context=multiprocessing.get_context("fork"))
    attempts = dict.fromkeys(todo, 0)
    pending = list(todo)
    while pending:
        with ProcessPoolExecutor(**kw) as ex:
            futs = {}
            for i in pending:
                attempts[i] += 1
                futs[ex.submit(_call, fn, work[i])] = i
            pending = []
            broken = False
            left = set(futs)
            while left:
                fin, left = wait(left, return_when=FIRST_COMPLETED)
                for f in fin:
                    i = futs[f]
                    try:
                        ok, value = f.result()
                    except BrokenProcessPool as e:
                        broken = True
                        if attempts[i] > options.retries:
                            finish(i, False, f"worker died ({e})", attempts[i])
                        else:
                            pending.append(i)
                        continue
                    finish(i, ok, value, attempts[i])
            if broken:
                log.warning("a worker process died; retrying %d tasks", len(pending))
        pending.sort()


def _run_ray(
    ray: Any,
    work: Sequence[Any],
    fn: Callable[[Any], Any],
    todo: list[int],
    options: DispatchOptions,
    fresh_process: bool,
    finish: Callable[[int, bool, Any, int], None],
) -> None:
    """The tasks as Ray tasks; a task whose worker or node died is resubmitted (at most
    ``options.retries`` times), then recorded failed with Ray's reason."""
    started = not ray.is_initialized()
    init: dict[str, Any] = {
        "include_dashboard": False,
        "logging_level": logging.WARNING,
        "log_to_driver": log.isEnabledFor(logging.INFO),
        "runtime_env": {"env_vars": dict(WORKER_ENV)},
    }
    if options.address is None:
        init["num_cpus"] = max(1, options.jobs)
    else:
        init["address"] = options.address
    if started:
        try:
            ray.init(**init)
        except Exception as e:  # noqa: BLE001 - Ray's connection errors vary by version
            where = f"--ray-address {options.address}" if options.address else "--backend ray"
            raise ForceplanError(
                f"{where}: cannot start or reach Ray ({type(e).__name__}: "
                f"{str(e).splitlines()[0] if str(e) else ''})"
            ) from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0, max_calls=1 if fresh_process else 0)(_call)
        fn_ref = ray.put(fn)
        attempts = dict.fromkeys(todo, 0)
        refs: dict[Any, int] = {}

        def submit(i: int) -> None:
            attempts[i] += 1
            refs[remote.remote(fn_ref, work[i])] = i

        for i in todo:
            submit(i)
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for r in ready:
                i = refs.pop(r)
                try:
                    ok, value = ray.get(r)
                except ray.exceptions.RayTaskError as e:  # the function itself (not _call) failed
                    finish(i, False, str(e).splitlines()[0], attempts[i])
                    continue
                except ray.exceptions.RayError as e:  # the worker or its node died
                    why = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
                    if attempts[i] > options.retries:
                        finish(i, False, f"worker died ({why})", attempts[i])
                    else:
                        log.warning("task %d: %s; retrying", i, why)
                        submit(i)
                    continue
                finish(i, ok, value, attempts[i])
    finally:
        if started:
            ray.shutdown()
