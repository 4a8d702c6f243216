"""Run independent jobs on a local process pool or a Ray cluster, with one overall progress bar.

Both paths run the same function (:func:`baselines.runner.run_job`) on the same pickled :class:`Job`; the
jobs report their current episode through ``progress.json`` in their run folders, which the bench polls
(so with Ray on several machines, ``--out`` must be on a filesystem they share).
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tqdm import tqdm

from baselines.runner import Job, run_job

__all__ = ["available_cores", "execute"]

POLL_S = 0.5


def available_cores() -> int:
    """The cores this process may run on (its affinity mask, not the machine's total)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _fraction(job: Job, since: float) -> tuple[float, float, str]:
    """How far a job is (0..1), how far it was when this bench started it, and a short status line.

    Both come from the job's progress.json. Its ``from_episode`` is where the run started (or resumed); a
    file written before ``since`` (a time.time()) is a bench's before this one, none of whose work is ours.
    """
    path = Path(job.folder) / "progress.json"
    try:
        data = json.loads(path.read_text())
        fresh = path.stat().st_mtime >= since
    except (OSError, ValueError):
        return 0.0, 0.0, ""
    status = data.get("status")
    if status not in ("running", "paused", "finished"):
        return 0.0, 0.0, ""
    # A run is weighted up to where this bench takes it (Job.cost: its budget, or --until), so its
    # fraction is of that too.
    episodes = max(1, data.get("episodes", 1))
    stop = max(1, job.stop or episodes)
    fraction = 1.0 if status == "finished" else min(1.0, data.get("episode", 0) / stop)
    started = min(1.0, data["from_episode"] / stop) if fresh and "from_episode" in data else fraction
    line = f"{job.agent}@{job.task.split('-')[0]}#{job.seed} {data.get('episode', 0)}/{episodes}"
    return fraction, started, line if status == "running" else ""


class _Progress:
    """One bar over all runs, weighted by each run's expected cost so the ETA means something.

    A run's weight is its ``Job.cost``; a running run contributes its share of episodes done. The bar's
    ``initial`` is what the runs had done before this bench started them (where each resumed, from its
    progress.json), so that the rate and the ETA count only the work of this bench: on a fresh machine
    every resumed run is first seen at 0 and then at its checkpoint, a jump that is no work of ours.
    """

    def __init__(self, jobs: list[Job], enabled: bool) -> None:
        self.jobs, self.done = jobs, 0
        self.finished: set[str] = set()
        self.weight = {job.name: max(job.cost, 1e-9) for job in jobs}
        self.since = time.time()
        n, initial, _ = self._measure()
        self.bar = tqdm(
            total=sum(self.weight.values()),
            initial=initial,
            desc="bench",
            disable=not enabled,
            dynamic_ncols=True,
            mininterval=1.0,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}] {postfix}",
            file=sys.stderr,
        )
        self.bar.n = n

    def _measure(self) -> tuple[float, float, list[str]]:
        """The bar's position, its start (what this bench did not do) and the running runs' lines."""
        n = initial = 0.0
        lines = []
        for job in self.jobs:
            fraction, started, line = _fraction(job, self.since)
            # A run counts as done once its result is back.
            fraction = 1.0 if job.name in self.finished else min(fraction, 0.99)
            n += fraction * self.weight[job.name]
            initial += min(started, fraction) * self.weight[job.name]
            if line:
                lines.append(line)
        return n, initial, lines

    def update(self) -> None:
        n, initial, lines = self._measure()
        if not self.bar.disable:  # a disabled tqdm has no initial
            self.bar.initial = initial
        self.bar.n = n
        self.bar.set_postfix_str(f"runs done {self.done}/{len(self.jobs)} | " + " | ".join(lines), refresh=False)
        self.bar.refresh()

    def finish(self, job: Job, result: dict[str, Any]) -> None:
        self.done += 1
        self.finished.add(job.name)
        status = result["status"]
        if status == "failed":
            self.bar.write(f"FAILED {job.name}:\n{result['traceback']}", file=sys.stderr)
        else:
            self.bar.write(f"{status} {job.name} ({result.get('wall_s', 0.0):.0f} s)", file=sys.stderr)
        self.update()

    def close(self) -> None:
        self.bar.close()


def execute(
    jobs: list[Job], workers: int, ray_address: str | None = None, progress: bool = True
) -> dict[str, dict[str, Any]]:
    """Run every job; returns each job's result by name. A failed job is reported, not raised."""
    bar = _Progress(jobs, progress)
    results: dict[str, dict[str, Any]] = {}
    try:
        runner = _ray_jobs if ray_address is not None else _pool_jobs
        for job, result in runner(jobs, workers, ray_address, bar.update):
            results[job.name] = result
            bar.finish(job, result)
    finally:
        bar.close()
    return results


def _pool_jobs(
    jobs: list[Job], workers: int, _address: str | None, tick: Callable[[], None]
) -> Iterator[tuple[Job, dict[str, Any]]]:
    # spawn, not fork: torch and MuJoCo's GL contexts do not survive a fork.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, context, initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
        pending: dict[Future[dict[str, Any]], Job] = {pool.submit(run_job, job): job for job in jobs}
        while pending:
            finished, _ = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            tick()
            for future in finished:
                job = pending.pop(future)
                yield job, _result(job, future.result)


PARENT_POLL_S = 2.0
"""Seconds between a worker's checks that the bench that started it is alive."""


def die_with_parent(parent: int) -> None:
    """A pool worker's initializer: a thread that ends the worker once the bench process ``parent`` is gone.

    A worker keeps training its run to the end otherwise: killed with SIGKILL (a machine's watchdog, a
    timeout), the bench leaves its workers behind, which take the cores and, worse, go on writing into run
    folders that a restarted bench (whose folder lock the dead one no longer holds) resumes at the same time.
    The worker exits at once; its run resumes from its last checkpoint, as after any stop.
    """
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:  # reparented: the bench has died
                os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _result(job: Job, get: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    try:
        return get()
    except Exception as e:  # the worker process died (e.g. killed for memory): report, go on
        import traceback

        return {"name": job.name, "status": "failed", "traceback": "".join(traceback.format_exception(e))}


@contextmanager
def _ray(address: str) -> Iterator[Any]:
    try:
        import ray
    except ImportError as e:
        raise SystemExit("--ray needs Ray: pip install 'tilted-baselines[ray]' (with -c constraints.txt)") from e
    started = not ray.is_initialized()
    if started:
        # "auto": Ray's own rule: join the cluster this machine belongs to (RAY_ADDRESS, `ray start`),
        # else start a local instance for this bench.
        ray.init(
            address=None if address == "auto" else address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _ray_jobs(
    jobs: list[Job], workers: int, address: str | None, tick: Callable[[], None]
) -> Iterator[tuple[Job, dict[str, Any]]]:
    assert address is not None
    with _ray(address) as ray:
        remote = ray.remote(run_job)
        pending = {remote.options(num_cpus=max(1, job.threads)).remote(job): job for job in jobs}
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            tick()
            for ref in finished:
                job = pending.pop(ref)
                yield job, _result(job, functools.partial(ray.get, ref))
