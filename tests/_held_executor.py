"""An executor whose tasks beyond the first few wait to be released: a test sees which of the
tasks submitted but not started the caller cancels."""

from __future__ import annotations

import threading
from concurrent.futures import Executor, Future


class HeldExecutor(Executor):
    """Runs its first ``run_now`` tasks as they are submitted and holds the others, pending
    and never started until `release`: what the caller cancels of them stays cancelled.

    Args:
        run_now: tasks run at once, in ``submit``.
        release_after_s: if given, `release` runs by itself after this many seconds (so that
            a caller that fails to cancel ends the test instead of waiting forever).
    """

    def __init__(self, run_now: int, release_after_s: float | None = None) -> None:
        self.run_now = run_now
        self.held: list[tuple[Future, object, tuple, dict]] = []
        self._lock = threading.Lock()
        self._timer = None
        if release_after_s is not None:
            self._timer = threading.Timer(release_after_s, self.release)
            self._timer.daemon = True
            self._timer.start()

    def submit(self, fn, /, *args, **kwargs):
        future: Future = Future()
        with self._lock:
            now = self.run_now > 0
            if now:
                self.run_now -= 1
            else:
                self.held.append((future, fn, args, kwargs))
        if now:
            future.set_running_or_notify_cancel()
            try:
                future.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # the future carries it
                future.set_exception(exc)
        return future

    def release(self) -> int:
        """Run the held tasks not cancelled; returns how many ran."""
        with self._lock:
            held, self.held = list(self.held), []
        ran = 0
        for future, fn, args, kwargs in held:
            if future.set_running_or_notify_cancel():
                future.set_result(fn(*args, **kwargs))
                ran += 1
        return ran

    def cancelled(self) -> int:
        """How many held tasks were cancelled."""
        with self._lock:
            return sum(future.cancelled() for future, _, _, _ in self.held)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop the release timer (the held tasks stay as they are)."""
        if self._timer is not None:
            self._timer.cancel()
