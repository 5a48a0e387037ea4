"""Executors: where independent jobs run (plumbing, no numerics).

Cross-validation folds, named splits, kernel variants (:mod:`lfdkit.evaluation`) and whole
task runs (``lfdkit sweep``, :mod:`lfdkit.sweep`) are independent jobs: a picklable job object
and a module-level function ``fn(job) -> result``. An executor maps such a function over a list
of jobs and yields the results **in the order of the jobs**, whatever order they finish in, so
that what is made from them (``report.json``'s metrics, in insertion order) is the serial run's:

- :class:`SerialExecutor` (``--jobs 1``, the default): in this process, one job after another.
- :class:`ProcessExecutor` (``--jobs N``): ``N`` local worker processes
  (:class:`concurrent.futures.ProcessPoolExecutor`; how they start: :func:`start_method`).
- :class:`RayExecutor` (``--executor ray``): tasks of a Ray cluster, one CPU each: the cluster
  at ``--ray-address`` or ``$RAY_ADDRESS``, else a local one started on demand with
  ``ray.init(num_cpus=N)`` (``--jobs N``; all the machine's CPUs without it) and shut down
  after. Ray is an optional extra: ``pip install 'lfdkit[ray]'``.

Bit-identical results: a job takes nothing from the process it runs in (its inputs, the task
spec and any seed are in the job; :func:`job_seed` derives a job's seed from the run's seed
and the job's position in the list, never from the scheduling), and every worker runs torch and
the BLAS libraries on **one** thread (:func:`single_thread_worker`), as the serial run does by
default (``--threads`` / ``$LFDKIT_THREADS``, default 1; small GP problems always run on one
thread, :mod:`lfdkit.gp.threads`). The main process keeps its own ``--threads`` setting.

A job's error reaches the caller as the same error class with the same message (an
:class:`~lfdkit.errors.LfdkitError` is printed as one line by the CLI; the worker's traceback
is attached as a note for ``--debug``). An interrupt (Ctrl-C) stops the workers.

This module is cheap to import (the CLI builds its parsers with :func:`add_arguments`); the
pool, torch and Ray are imported only when jobs run.
"""

from __future__ import annotations

import argparse
import os
import pickle
import signal
import traceback
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, TypeVar

from lfdkit.errors import LfdkitError, SpecError

J = TypeVar("J")
R = TypeVar("R")

#: ``--executor`` choices.
EXECUTOR_NAMES = ("local", "ray")
#: How to install the optional Ray extra (named in errors and docs).
RAY_INSTALL = "pip install 'lfdkit[ray]'"


class Executor(Protocol):
    """Maps a job function over jobs; results in the order of the jobs."""

    #: how many jobs may run at once (1: serial)
    workers: int

    def map(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """``fn(job)`` for every job, yielded in the order of ``jobs``."""
        ...

    def start(self) -> None:
        """Get the workers going without waiting for them (a Ray cluster: connect or start it), so
        that their start overlaps the caller's own work; :meth:`map` starts them otherwise."""
        ...

    def close(self) -> None:
        """Stop the workers (and a Ray cluster this executor started)."""
        ...


def job_seed(seed: int, index: int) -> int:
    """The seed of job ``index`` (its position in the job list) of a run with ``seed``: a 63-bit
    integer from ``numpy.random.SeedSequence(seed, spawn_key=(index,))``, the same whichever
    worker runs the job and whenever."""
    import numpy as np

    return int(np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(1, np.uint64)[0] >> 1)


# ---------------------------------------------------------------------------------------------
# worker side


def single_thread_worker() -> None:
    """Run torch and the BLAS/OpenMP libraries of this process on one thread (workers only)."""
    import torch

    if torch.get_num_threads() != 1:
        torch.set_num_threads(1)
    global _blas_limit
    if _blas_limit is None:
        try:
            from threadpoolctl import threadpool_limits

            import scipy.linalg  # noqa: F401  (loads scipy's BLAS so that the limit reaches it)
        except ImportError:  # pragma: no cover - a declared dependency
            _blas_limit = False
        else:
            _blas_limit = threadpool_limits(limits=1)  # kept: the limit lasts for the worker's life


_blas_limit: Any = None


def _init_process_worker() -> None:
    """Initializer of a local worker process: one thread; Ctrl-C is the main process's business
    (it stops the workers), so the workers ignore SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the CLI's handler (a forked worker inherits it)
    os.environ["LFDKIT_WORKER"] = "1"
    _forget_parent_run_folders()
    _exit_with_parent()
    single_thread_worker()


def _forget_parent_run_folders() -> None:
    """A forked worker closes its copies of the parent's run-folder descriptors (the folder and
    its lock): a worker outliving a killed parent must not keep the folder locked. Closing a copy
    never releases the parent's ``flock`` (it lasts until every copy is closed)."""
    from lfdkit import runfolder

    for folder in list(runfolder._open_folders):
        for fd in (folder._lock, folder._root):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
    runfolder._open_folders.clear()


def _exit_with_parent(period_s: float = 1.0) -> None:
    """End this worker when its parent process is gone (killed: no shutdown reaches the pool)."""
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="lfdkit-parent-watch", daemon=True).start()


def _warm_up() -> None:
    """A worker's first job: import what fold jobs need and load the plugin registry (a broken
    plugin is reported by the job that needs it, not here)."""
    try:
        import lfdkit.evaluation  # noqa: F401
        from lfdkit.registry import get_registry

        get_registry()
    except Exception:
        pass


class _Failure:
    """A job's exception, carried back to the caller in a form that unpickles to the same class
    and message (``SpecError`` keeps its ``problems``; an exception that does not survive
    pickling becomes an :class:`LfdkitError` naming its type)."""

    def __init__(self, exc: BaseException):
        self.trace = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.problems = list(exc.problems) if isinstance(exc, SpecError) else None
        self.message = str(exc)
        self.exc: BaseException | None
        try:
            self.exc = None if self.problems is not None else pickle.loads(pickle.dumps(exc))
        except Exception:
            self.exc = None

    def error(self) -> BaseException:
        if self.problems is not None:
            exc: BaseException = SpecError(self.problems)
        elif self.exc is not None:
            exc = self.exc
        else:
            exc = LfdkitError(self.message)
        exc.add_note(f"in a worker:\n{self.trace}")
        return exc


def run_job(fn: Callable[[J], R], job: J) -> R | _Failure:
    """Run ``fn(job)`` in a worker on one thread; an exception is returned as a :class:`_Failure`."""
    single_thread_worker()
    try:
        return fn(job)
    except Exception as exc:
        return _Failure(exc)


def _unwrap(result: Any) -> Any:
    if isinstance(result, _Failure):
        raise result.error()
    return result


# ---------------------------------------------------------------------------------------------
# executors


class SerialExecutor:
    """One job after another in this process (``--jobs 1``)."""

    workers = 1

    def start(self) -> None:
        pass

    def map(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        for job in jobs:
            yield fn(job)

    def close(self) -> None:
        pass


#: ``$LFDKIT_START_METHOD``: how worker processes are started (``fork``, ``forkserver``, ``spawn``)
START_METHOD_ENV = "LFDKIT_START_METHOD"


def start_method() -> str:
    """How :class:`ProcessExecutor` starts its workers: ``$LFDKIT_START_METHOD`` if set; else
    ``fork`` on Linux, the moment the run starts, while torch runs on one thread (``--threads``
    1, the default): a forked worker has lfdkit, torch and the plugins imported already and
    starts in milliseconds (as torch's own ``DataLoader`` workers, which also run one thread);
    else ``forkserver`` where the platform has it (the workers then import lfdkit once, about a
    second each), else ``spawn``."""
    import multiprocessing
    import sys

    methods = multiprocessing.get_all_start_methods()
    chosen = os.environ.get(START_METHOD_ENV, "").strip()
    if chosen:
        if chosen not in methods:
            raise LfdkitError(f"{START_METHOD_ENV}: expected one of {', '.join(methods)}, got {chosen!r}")
        return chosen
    if sys.platform.startswith("linux") and "fork" in methods:
        import torch

        if torch.get_num_threads() == 1:
            return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


class ProcessExecutor:
    """``workers`` local processes (:class:`concurrent.futures.ProcessPoolExecutor`), started
    when the first jobs are submitted and reused until :meth:`close`."""

    def __init__(self, workers: int):
        if workers < 1:
            raise LfdkitError(f"--jobs: expected a whole number >= 1, got {workers}")
        self.workers = int(workers)
        self._pool: Any = None

    def _start(self) -> Any:
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            context = multiprocessing.get_context(start_method())
            if context.get_start_method() == "forkserver":  # workers forked from a server that imported these
                context.set_forkserver_preload(["lfdkit.executors", "lfdkit.pipeline", "lfdkit.evaluation"])
            self._pool = ProcessPoolExecutor(self.workers, mp_context=context, initializer=_init_process_worker)
        return self._pool

    def start(self) -> None:
        """Start the worker processes now, each importing lfdkit and loading the plugins in the
        background (:func:`_warm_up`): a worker's start costs about as much as ``import torch``."""
        if self._pool is None:
            pool = self._start()
            for _ in range(self.workers):  # one per worker: the pool starts a process per waiting job
                pool.submit(_warm_up)

    def map(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        jobs = list(jobs)
        if not jobs:
            return
        from concurrent.futures.process import BrokenProcessPool

        pool = self._start()
        futures = [pool.submit(run_job, fn, job) for job in jobs]
        try:
            for fut in futures:
                try:
                    result = fut.result()
                except BrokenProcessPool as exc:
                    raise LfdkitError(f"--jobs {self.workers}: a worker process ended abruptly (killed, out "
                                      "of memory, or it could not start; run without --jobs to see the "
                                      "error in this process)") from exc
                yield _unwrap(result)
        except BaseException:  # a job failed, or an interrupt: the rest is not wanted
            for fut in futures:
                fut.cancel()
            self._stop_workers()
            raise

    def _stop_workers(self) -> None:
        """End the worker processes now (running jobs included) and forget the pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
        if terminate is not None:
            terminate()
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=5)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Tasks on a Ray cluster (one CPU each): the cluster at ``address`` (``--ray-address`` or
    ``$RAY_ADDRESS``), else a local cluster of ``workers`` CPUs (all CPUs when ``None``) started
    on the first jobs and shut down by :meth:`close`. A Ray session that is already initialised
    in this process is used as it is."""

    def __init__(self, workers: int | None = None, address: str | None = None):
        import importlib.util

        if importlib.util.find_spec("ray") is None:  # refused before any work, not at the first jobs
            raise LfdkitError(f"--executor ray: Ray is not installed; install it with {RAY_INSTALL}")
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.num_cpus = workers
        self.workers = workers or os.cpu_count() or 1
        self._ray: Any = None
        self._started = False
        self._remote: Any = None

    def _start(self) -> Any:
        if self._ray is None:
            try:
                import ray
            except ImportError:
                raise LfdkitError(f"--executor ray: Ray is not installed; install it with {RAY_INSTALL}") from None
            if not ray.is_initialized():
                kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
                try:
                    if self.address:
                        ray.init(address=self.address, **kwargs)
                    else:
                        ray.init(num_cpus=self.num_cpus, **kwargs)
                except Exception as exc:  # ConnectionError, a bad address, ...
                    where = f"the cluster at {self.address}" if self.address else "a local cluster"
                    raise LfdkitError(f"--executor ray: cannot start or reach {where}: "
                                      f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                                      ) from exc
                self._started = True
            self.workers = int(ray.cluster_resources().get("CPU", self.workers))
            self._remote = ray.remote(num_cpus=1, max_retries=0)(run_job)
            self._ray = ray
        return self._ray

    def start(self) -> None:
        self._start()

    def map(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        jobs = list(jobs)
        if not jobs:
            return
        ray = self._start()
        refs = [self._remote.remote(fn, job) for job in jobs]
        try:
            for ref in refs:
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the cluster's own failure (a lost worker, ...)
                    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
                    raise LfdkitError(f"--executor ray: a job failed in the cluster: {type(exc).__name__}"
                                      f"{': ' + lines[-1] if lines else ''}") from exc
                yield _unwrap(result)
        except BaseException:  # cancel what has not finished (a finished task is left alone)
            try:
                _, pending = ray.wait(refs, num_returns=len(refs), timeout=0)
                for ref in pending:
                    ray.cancel(ref)
            except Exception:  # the cluster is gone
                pass
            raise

    def close(self) -> None:
        if self._ray is not None and self._started:
            self._ray.shutdown()
        self._ray, self._started, self._remote = None, False, None


def make_executor(jobs: int | None = 1, executor: str = "local", ray_address: str | None = None) -> Executor:
    """The executor the options ask for: ``local`` with ``jobs`` 1 (or None) is serial, more is
    :class:`ProcessExecutor`; ``ray`` is :class:`RayExecutor` (``jobs``: CPUs of a local cluster)."""
    if executor not in EXECUTOR_NAMES:
        raise LfdkitError(f"--executor: expected one of {', '.join(EXECUTOR_NAMES)}, got {executor!r}")
    if jobs is not None and (isinstance(jobs, bool) or int(jobs) < 1):
        raise LfdkitError(f"--jobs: expected a whole number >= 1, got {jobs!r}")
    if executor == "ray":
        return RayExecutor(jobs, ray_address)
    if ray_address:
        raise LfdkitError("--ray-address: only used with --executor ray")
    return SerialExecutor() if not jobs or jobs == 1 else ProcessExecutor(int(jobs))


# ---------------------------------------------------------------------------------------------
# command-line options (shared by `lfdkit run` and `lfdkit sweep`)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--jobs N``, ``--executor {local,ray}`` and ``--ray-address ADDR``."""
    parser.add_argument("--jobs", "-j", type=_positive_int, default=None, metavar="N",
                        help="run independent jobs (folds, splits, variants; sweep combinations) on N "
                             "worker processes, each on one thread; results equal the serial run's "
                             "(default 1: in this process; with --executor ray: the CPUs of a local cluster)")
    parser.add_argument("--executor", choices=EXECUTOR_NAMES, default="local",
                        help="where the jobs run: local processes (default) or a Ray cluster "
                             f"(optional extra: {RAY_INSTALL})")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="with --executor ray: the cluster to use (default $RAY_ADDRESS; without "
                             "either, a local cluster is started for the run)")


def from_args(args: argparse.Namespace) -> Executor:
    """The executor of parsed :func:`add_arguments` options."""
    return make_executor(getattr(args, "jobs", None), getattr(args, "executor", "local"),
                         getattr(args, "ray_address", None))

