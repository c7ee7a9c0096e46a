"""Where runs execute: inline, in local worker processes, or on a Ray cluster.

Every executor offers `imap(fn, items)`, yielding `(item, fn(item))` pairs as they finish (in
completion order). The sweep only ever gives them pure functions of their item, so the
records are the same whatever runs them and on how many workers; the tests compare the
records of all three, minus wall times, for equality.

Local workers are started with the 'spawn' context, never 'fork': a forked child would
inherit MuJoCo and EGL state (GL contexts do not survive a fork) and any threads of the
parent. Each spawned worker imports the package afresh, which costs about a second and a
half per pool; `make_executor`'s pool therefore serves every sweep of an invocation.

Workers die with their parent: each watches, from a daemon thread, whether it has been
re-parented (its parent was killed, say by the OOM killer, without a chance to stop the
pool) and then exits at once, so no orphaned worker keeps computing or holding memory (and
the resource tracker, whose pipe they hold, exits with them).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Protocol, TypeVar

import tdrl_mj

T = TypeVar("T")
R = TypeVar("R")
EXECUTORS = ("local", "ray")


class ExecutorError(RuntimeError):
    """An executor cannot start, or a worker died; finished results are kept."""


class ExecutorStartError(ExecutorError):
    """The executor cannot start where the user pointed it (a Ray address): their input."""


@contextlib.contextmanager
def stderr_captured() -> Iterator[None]:
    """Hold what native code writes to fd 2 inside the block (Ray's C++ client logs a line a
    second while it retries a wrong address); it is written out only if the block succeeds,
    so a failure is the one line the caller raises."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        sys.stderr.write(held.read().decode("utf-8", "replace"))


class Executor(Protocol):
    def imap(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]: ...

    def close(self) -> None: ...


class LocalExecutor:
    """`workers` processes from a spawn-context pool; `workers=1` runs inline (no pool).

    With `keep_pool` the pool outlives an `imap` and serves the next one until `close`
    (the reproduction runs a dozen sweeps: a fresh pool each costs ~1.6 s of both cores,
    spawning and importing); an `imap` that does not finish — an error, an interrupt, a
    worker that died — shuts it down as before, so the next starts clean. Without it each
    `imap` owns its pool."""

    def __init__(self, workers: int = 1, *, context: str = "spawn",
                 keep_pool: bool = False) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        if context == "fork":
            raise ValueError("the 'fork' context is unsafe with MuJoCo/EGL; use 'spawn' or "
                             "'forkserver'")
        self.workers, self.context, self.keep_pool = workers, context, keep_pool
        self._pool: ProcessPoolExecutor | None = None

    def _open(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context(self.context),
                initializer=exit_with_parent,
                initargs=(os.getpid() if self.context == "spawn" else None,))
        return self._pool

    def imap(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        if self.workers == 1:
            for item in items:
                yield item, fn(item)
            return
        pool = self._open()
        finished = False
        try:
            futures: dict[Future, T] = {pool.submit(fn, item): item for item in items}
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    item = futures.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool as exc:
                        raise ExecutorError(f"a worker process died ({exc}); "
                                            "re-run the same command to resume") from None
                    yield item, result
            finished = True
        finally:
            if not (finished and self.keep_pool):
                self.close()

    def close(self) -> None:
        """Shut the pool down (cancelling what has not started); a later `imap` opens a
        new one."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


PARENT_POLL_S = 0.5
"""How often a worker checks that its parent is alive (seconds)."""


def exit_with_parent(parent: int | None, poll_s: float = PARENT_POLL_S) -> None:
    """Pool initializer: start a daemon thread that ends this worker as soon as its parent
    process is gone (the worker is re-parented, its parent pid changes). `parent` is the
    pool's process, passed in because it may have died while this worker was importing;
    None (forkserver: the server is the parent) takes the parent seen now."""
    parent = os.getppid() if parent is None else parent

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ExecutorError("the Ray executor needs Ray: pip install 'tdrl_mj[ray]' "
                            "(or pip install 'ray[default]')") from None
    return ray


def _package_root() -> str:
    """The directory that holds the `tdrl_mj` package (for workers' PYTHONPATH)."""
    return str(Path(__file__).resolve().parents[2])


class RayExecutor:
    """Runs as Ray tasks (one CPU each). `address=None` starts a private local instance
    (`num_cpus` wide); an address ('auto', 'ray://host:10001') joins a cluster.

    Workers must import `tdrl_mj`: on a local instance they get this checkout on their
    PYTHONPATH; on a cluster the package is shipped with the job (`py_modules`) unless
    `ship_code=False` says it is installed there already.
    """

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None,
                 ship_code: bool = True) -> None:
        self.address, self.num_cpus, self.ship_code = address, num_cpus, ship_code
        self._started = False

    def _ensure_started(self) -> Any:
        ray = _import_ray()
        if ray.is_initialized():
            return ray
        if self.address is None:
            path = os.pathsep.join(p for p in (_package_root(), os.environ.get("PYTHONPATH"))
                                   if p)
            runtime_env: dict[str, Any] = {"env_vars": {"PYTHONPATH": path}}
        else:
            runtime_env = ({"py_modules": [str(Path(tdrl_mj.__file__).parent)]}
                           if self.ship_code else {})
        try:
            with stderr_captured():
                ray.init(address=self.address, num_cpus=self.num_cpus if self.address is None
                         else None, runtime_env=runtime_env, include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
        except Exception as exc:  # Ray raises many types; the user needs one line
            where = self.address or "a local instance"
            fix = "; check --ray-address" if self.address else ""
            raise ExecutorStartError(f"cannot start Ray on {where}: "
                                     f"{str(exc).splitlines()[0] if str(exc) else exc!r}"
                                     f"{fix}") from None
        self._started = True
        return ray

    def imap(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        ray = self._ensure_started()
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        pending = {remote.remote(item): item for item in items}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                ref = done[0]
                item = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise ExecutorError(f"a Ray task failed ({type(exc).__name__}); "
                                        "re-run the same command to resume") from exc
                yield item, result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shut down the local instance this executor started, or disconnect from the
        cluster it joined (the cluster keeps running)."""
        if self._started:
            _import_ray().shutdown()
            self._started = False


def make_executor(kind: str = "local", *, workers: int = 1,
                  address: str | None = None) -> Executor:
    """The executor named by the CLI's --executor."""
    if kind == "local":
        return LocalExecutor(workers, keep_pool=True)  # its callers close it
    if kind == "ray":
        return RayExecutor(address, num_cpus=workers if address is None else None)
    raise ValueError(f"unknown executor {kind!r} (use one of {', '.join(EXECUTORS)})")
