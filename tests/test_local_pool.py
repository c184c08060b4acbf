"""The local back end's process pool, stopped mid-map (what Ctrl-C or SIGTERM does to a
sweep): its workers are killed and its manager thread has ended when the map returns.

The pool is now joined after the kill (``shutdown(wait=True)``), so its queues are freed
in the stopping thread. Before, the manager thread could still be freeing them while the
process exited, and multiprocessing's resource tracker then warned of a leaked semaphore
on stderr. That race is too rare for a unit test: a process that SIGTERMs itself
mid-map showed the warning in 2 of 240 runs before the change and 0 of 240 after. This
test checks what the stop leaves behind, not the race.
"""

from __future__ import annotations

import threading
import time

from locoadapt.parallel.local import LocalBackend


def _nap(seconds: float, threads: int) -> float:
    time.sleep(seconds)
    return seconds


def test_a_stopped_map_leaves_no_pool_thread_or_worker():
    before = set(threading.enumerate())
    outcomes = LocalBackend(workers=2).map_unordered(_nap, [0.0, 600.0, 600.0])
    first = next(outcomes)
    assert first.error is None and first.value == 0.0
    pool_threads = [t for t in set(threading.enumerate()) - before if t.is_alive()]
    assert pool_threads                  # the pool's manager thread, while it runs
    workers = [p for t in pool_threads for p in (getattr(t, "processes", None) or {}).values()]
    t0 = time.monotonic()
    outcomes.close()                     # the caller stops iterating, as an interrupt does
    assert time.monotonic() - t0 < 60    # the 600 s jobs were killed, not waited for
    left = [t.name for t in set(threading.enumerate()) - before if t.is_alive()]
    assert not left, left
    assert all(not p.is_alive() for p in workers)
