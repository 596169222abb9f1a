"""Paced release of the rig's samples: each block spread over its period in small groups.

The model is cheap per sample but not per call (~2-3 ms a call whatever its size on the steel
preset), so the sim node computes a block of samples (50 ms) at a time -- one block *ahead* of
the wall clock -- and hands the block to a :class:`Pacer`, which releases it in groups of a few
samples (:func:`group_slices`), each at the instant its last sample falls due:

    release of group [i, j) = wall0 + t[j - 1] / real_time_factor

so no sample is published before its own instant, and one is published at most
(group - 1) / sample_rate plus the thread's wake-up jitter after it.  Stamps are untouched
(start + k / rate, set by the stream).  Why: a subscriber with a shallow queue (best effort,
keep last 5: ``ros2 topic hz``, the sensor-data QoS, small bridge queues) keeps only the newest
5 samples of each burst; a 50 ms block of 137 samples sent at once lost 96 % of them, groups
of 5 every 1.82 ms (the default) lose none while the reader keeps up.  Groups of 5 against 4
(session 8, four alternated runs each, the depth-5 subscriber the only reader): 21.8-24.6 %
of a core against 23.3-26.9 %, the subscriber getting 2,308-2,361 against 2,163-2,435 Hz:
one wake-up of the thread in five samples instead of four, nothing lost for it.

The pacer is one daemon thread with a heap of (release instant, job); jobs are plain callables
(the node's publish calls), run in release order, never early.  ROS-free: the clock and sleep
are injectable for tests.
"""

__all__ = ['group_slices', 'Pacer', 'PacerStats']

import heapq
import itertools
import threading
import time
from dataclasses import dataclass
from typing import Callable, List

import numpy as np


def group_slices(n: int, group: int) -> List[slice]:
    """Consecutive slices of at most ``group`` samples covering range(n); group <= 0: one slice."""
    if n <= 0:
        return []
    if group <= 0 or group >= n:
        return [slice(0, n)]
    return [slice(i, min(i + group, n)) for i in range(0, n, group)]


def release_instants(t: np.ndarray, slices: List[slice], wall0: float,
                     real_time_factor: float) -> List[float]:
    """Wall instant [s, the pacer's clock] of each slice: its last sample's due time
    wall0 + t[last] / real_time_factor (t [s since the stream start])."""
    return [wall0 + float(t[s.stop - 1]) / real_time_factor for s in slices]


@dataclass
class PacerStats:
    """What the pacer did: jobs run, failed (raised; the last error's text), and lateness [s]
    (run instant minus the job's lateness reference, worst and in total for a mean)."""
    jobs: int = 0
    failed: int = 0
    last_error: str = ''
    worst_lateness_s: float = 0.0
    lateness_sum_s: float = 0.0


class Pacer:
    """Runs submitted jobs at their release instants from one background thread.

    ``submit(release_s, job, due_s=None)``: run ``job()`` at ``release_s`` [s on ``clock``];
    its lateness is counted against ``due_s`` (default ``release_s``; jobs that should stay out
    of the figure, such as batched joint states, pass ``due_s=float('nan')``).  A job that raises
    is counted in ``stats.failed`` and the thread goes on.  The thread sleeps in steps of at
    most ``poll_s`` [s] (a job submitted for earlier than the queue's head waits that long at
    most) and runs every job that is due at once, in release order.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic, poll_s: float = 0.005,
                 name: str = 'fourbar-pacer') -> None:
        self.clock = clock
        self.poll_s = float(poll_s)
        self.stats = PacerStats()
        self._heap: list = []
        self._seq = itertools.count()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._running = 0                    # jobs taken off the heap but not finished
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, release_s: float, job: Callable[[], None],
               due_s: float | None = None) -> None:
        """Schedule ``job`` at ``release_s`` [s]; lateness counted against ``due_s``."""
        with self._lock:
            heapq.heappush(self._heap, (float(release_s), next(self._seq), job,
                                        float(release_s if due_s is None else due_s)))

    @property
    def pending(self) -> int:
        """Jobs not yet finished (queued or running)."""
        with self._lock:
            return len(self._heap) + self._running

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until every submitted job has run (True) or ``timeout_s`` [s] passes."""
        end = time.monotonic() + timeout_s
        while self.pending:
            if time.monotonic() >= end or not self._thread.is_alive():
                return False
            time.sleep(0.002)
        return True

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Drop what is queued, stop the thread; True if it ended within ``timeout_s`` [s]."""
        self._stop.set()
        with self._lock:
            self._heap.clear()
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _due(self, now: float) -> tuple:
        """Pop every job due at ``now`` (under the lock); counts them as running."""
        heap, due = self._heap, []
        with self._lock:
            while heap and heap[0][0] <= now:
                due.append(heapq.heappop(heap))
            self._running += len(due)
            head = heap[0][0] if heap else None
        return due, head

    def _run(self) -> None:
        clock, st, stop, sleep = self.clock, self.stats, self._stop, time.sleep
        while not stop.is_set():
            due, head = self._due(clock())
            for _, _, job, due_s in due:
                if stop.is_set():
                    break
                try:
                    job()
                except Exception as exc:  # noqa: BLE001 - counted and reported, goes on
                    st.failed += 1
                    st.last_error = f'{type(exc).__name__}: {exc}'
                late = clock() - due_s
                st.jobs += 1
                if late == late:                 # not NaN
                    st.lateness_sum_s += late
                    if late > st.worst_lateness_s:
                        st.worst_lateness_s = late
            if due:
                with self._lock:
                    self._running -= len(due)
                continue
            wait = self.poll_s if head is None else min(self.poll_s, head - clock())
            if wait > 0:
                sleep(wait)
