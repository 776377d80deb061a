"""Executors: where the stage code runs. The same function (``process.process_input``) runs in each.

* ``local`` (default): a process pool of ``workers`` processes on this machine (``workers = 1`` runs
  in this process, which is what a debugger or a notebook wants), with a progress bar
  (``wmlabel.progress``: stderr, only on a terminal).
* ``ray``: one Ray task per input file, on a local Ray instance started for the run (``num_cpus =
  workers``) or on an existing cluster (``address``, e.g. ``ray://head:10001`` or ``auto``). On a
  cluster, the output root must be a filesystem every node sees, and ``wmlabel`` must be installed
  on the nodes (or shipped with a Ray runtime environment).

Results arrive as they finish (not in submission order); the runner records each one at once, so
an interrupted run keeps everything that finished. Pool workers watch their parent: when it dies
(even by SIGKILL) they exit within :data:`PARENT_POLL_S`, so no orphan keeps running and writing.
SIGTERM to the parent is handled like Ctrl-C (:func:`sigterm_as_interrupt`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from wmlabel.errors import InputError
from wmlabel.progress import progress_bar

EXECUTORS = ("local", "ray")
#: how often a pool worker checks that its parent is alive (seconds)
PARENT_POLL_S = 0.5
RAY_INSTALL_HINT = "--executor ray needs the 'ray' package: pip install 'weightless[cluster]'"


def _exit_when_orphaned(parent_pid: int) -> None:
    """Pool worker initializer: a daemon thread that ends the worker once its parent is gone (the
    worker is then re-parented, so ``os.getppid()`` changes). Outputs are written atomically, so an
    exit mid-write leaves at most a hidden temp file, which the next run removes."""

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While active (main thread only), SIGTERM raises KeyboardInterrupt, so a terminated run stops its
    workers and keeps its finished outputs exactly as after Ctrl-C."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: what a task whose worker died is reported with
WORKER_DIED = "the worker process died while processing this input (killed: out of memory?); the rest went on"


class LocalExecutor:
    """A process pool (``spawn`` start method: no state leaks from the parent into workers)."""

    name = "local"

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise InputError(f"--workers must be at least 1, got {workers}")
        self.workers = workers

    def map(
        self,
        fn: Callable,
        tasks: Sequence,
        on_result: Callable[[Any], None],
        *,
        show_progress: bool = True,
        description: str = "",
        on_crash: Callable[[Any, str], Any] | None = None,
    ) -> None:
        """``on_result(fn(task))`` for every task. A worker that dies (killed: what an out-of-memory kill does)
        breaks the pool; the tasks it took down are run again in a fresh one-worker pool, where the next death
        names its task: ``on_result(on_crash(task, reason))`` reports it and the rest goes on in a fresh pool.
        Without ``on_crash`` the death is raised."""
        with progress_bar(len(tasks), description, show=show_progress) as advance:
            if self.workers == 1 or len(tasks) == 1:
                for t in tasks:
                    on_result(fn(t))
                    advance()
                return
            todo, single = list(tasks), False
            while todo:
                lost = self._pool_map(fn, todo, 1 if single else self.workers, on_result, advance)
                if lost and on_crash is None:
                    raise RuntimeError(f"a worker process died while processing {lost[0]}")
                if lost and single:  # one worker, tasks in order: the first one lost is the one that was running
                    on_result(on_crash(lost[0], WORKER_DIED))
                    advance()
                    lost = lost[1:]
                    single = False
                elif lost:
                    single = True
                todo = lost

    def _pool_map(self, fn, tasks: list, workers: int, on_result, advance) -> list:
        """Run ``tasks`` in a fresh spawn pool; returns the tasks (in order) lost when a worker died, [] else."""
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(tasks)),
            mp_context=mp.get_context("spawn"),
            initializer=_exit_when_orphaned,
            initargs=(os.getpid(),),
        )
        order = {}
        try:
            for i, t in enumerate(tasks):
                order[pool.submit(fn, t)] = i
            futures, lost = set(order), []
            while futures:
                done, futures = wait(futures, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=order.get):
                    try:
                        res = f.result()
                    except BrokenProcessPool:
                        lost.append(order[f])
                        continue
                    on_result(res)
                    advance()
            pool.shutdown(wait=True)
            return [tasks[i] for i in sorted(lost)]
        except BaseException:
            # Ctrl-C: stop the workers now; their outputs are atomic, so at worst a hidden temp file is
            # left, which the next run removes.
            for p in list(getattr(pool, "_processes", {}).values()):
                p.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


class RayExecutor:
    """Ray tasks over the same stage function; a local instance unless ``address`` names a cluster."""

    name = "ray"

    def __init__(self, workers: int = 1, address: str | None = None):
        self.workers = max(1, workers)
        self.address = address

    def map(
        self,
        fn: Callable,
        tasks: Sequence,
        on_result: Callable[[Any], None],
        *,
        show_progress: bool = True,
        description: str = "",
        on_crash: Callable[[Any, str], Any] | None = None,  # Ray reports a lost task as its error already
    ) -> None:
        import ray

        started = False
        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if self.address:
                kwargs["address"] = self.address
            else:
                kwargs.update(num_cpus=self.workers, address="local")
            ray.init(**kwargs)
            started = True
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        try:
            with progress_bar(len(tasks), description, show=show_progress) as advance:
                refs = [remote.remote(t) for t in tasks]
                while refs:
                    done, refs = ray.wait(refs, num_returns=1)
                    on_result(ray.get(done[0]))
                    advance()
        except BaseException:
            for r in locals().get("refs", []):
                ray.cancel(r, force=True)
            raise
        finally:
            if started:
                ray.shutdown()


def check_executor(name: str, address: str | None = None) -> None:
    """Refuse an unknown executor, ``--address`` without Ray, and Ray when it is not installed —
    before any work is done."""
    if name not in EXECUTORS:
        raise InputError(f"unknown executor '{name}' (known: {', '.join(EXECUTORS)})")
    if name == "local" and address:
        raise InputError("--address is for --executor ray")
    if name == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise InputError(RAY_INSTALL_HINT) from None


def get_executor(name: str, *, workers: int = 1, address: str | None = None):
    check_executor(name, address)
    return LocalExecutor(workers) if name == "local" else RayExecutor(workers, address)
