"""Per-session workers over one bounded compute pool: a busy tab can only slow itself.

viser runs every GUI callback on one thread pool shared by all tabs. A callback that computes would
hold one of those threads, and a tab that sends updates fast would hold them all. So a callback
only records the new value (after validating it) and calls :meth:`SessionWorker.request`; the
session's own worker thread wakes, takes the *latest* state (requests that arrived meanwhile are
merged: latest value wins) and runs the heavy part on the shared :class:`ComputePool`.

Fairness: a worker has at most one job in the pool at a time and the pool serves jobs in arrival
order, so with S busy sessions each waits for at most S − 1 other jobs, however fast any one tab
sends. And a worker that is asked again as soon as it is done (a tab that sends faster than it can
be served) rests four times as long as its last batch took (at most 1 s) before the next one: no
session holds more than a fifth of the time of a compute thread (or of Python's global interpreter
lock, which the compiled kernels keep while they run), and an interactive tab, whose batches are
short (< 20 ms), is never held.
"""

from __future__ import annotations

import concurrent.futures
import logging
import threading
from collections.abc import Callable

log = logging.getLogger("armtol.viz")


def _one_kernel_thread() -> None:
    import numba

    numba.set_num_threads(1)


class ComputePool:
    """A bounded pool for the sessions' heavy work (kinematics, Monte Carlo, studies).

    ``workers`` threads, each running the compiled kernels on one thread of their own
    (``numba.set_num_threads(1)`` is per calling thread): a session's Monte Carlo cannot take every
    core while the kernel holds Python's interpreter lock, and two busy sessions use two cores.
    """

    def __init__(self, workers: int = 2) -> None:
        self.workers = int(workers)
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="armtol-compute",
                                                           initializer=_one_kernel_thread)

    def run(self, fn: Callable, *args):
        """Run ``fn(*args)`` on the pool and wait for its result (exceptions propagate)."""
        return self._pool.submit(fn, *args).result()

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


class SessionWorker:
    """One session's worker thread.

    ``process(kinds)`` is called on the worker thread with the set of request kinds gathered since
    the last call (for example ``{"view"}`` or ``{"view", "path"}``); it computes and draws.
    Exceptions are passed to ``on_error`` and the worker goes on.
    """

    def __init__(self, process: Callable[[set[str]], None], on_error: Callable[[BaseException], None],
                 name: str, max_rest: float = 1.0, rest_factor: float = 4.0) -> None:
        self._process = process
        self._on_error = on_error
        self._cond = threading.Condition()
        self._pending: set[str] = set()
        self._busy = False
        self._closed = False
        self.processed = 0  # batches processed (tests and benchmarks read it)
        self.max_rest = max_rest
        self.rest_factor = rest_factor
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def request(self, *kinds: str) -> None:
        """Ask for work; returns at once. Repeated requests before the worker wakes merge into one."""
        with self._cond:
            self._pending.update(kinds or ("view",))
            self._cond.notify()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until every request made so far has been processed (``False`` on timeout)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._closed or (not self._pending and not self._busy), timeout)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _loop(self) -> None:
        import time

        took = 0.0
        while True:
            with self._cond:
                if self._pending and took > 0.02:  # asked again at once after a long batch: rest first
                    self._cond.wait_for(lambda: self._closed, min(self.rest_factor * took, self.max_rest))
                self._cond.wait_for(lambda: self._closed or self._pending)
                if self._closed:
                    return
                kinds, self._pending = self._pending, set()
                self._busy = True
            t0 = time.perf_counter()
            try:
                self._process(kinds)
            except BaseException as exc:  # noqa: BLE001 - a failed update must not end the worker
                try:
                    self._on_error(exc)
                except Exception:  # noqa: BLE001
                    log.exception("error handler failed")
            finally:
                took = time.perf_counter() - t0
                with self._cond:
                    self._busy = False
                    self.processed += 1
                    self._cond.notify_all()
