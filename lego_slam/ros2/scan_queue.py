"""A bounded, counted scan queue between a subscription callback and a node's own processing thread.

The kit's scan-consuming nodes (``icp_odometry``, ``grid_mapper``) keep
their ``/scan`` callbacks short: the callback converts the message and
:meth:`ScanQueue.put` s it; the heavy work runs in the node's processing
thread (:meth:`ScanQueue.start`), which takes the oldest scan once the node
says it is ready.  Losses are counted, never silent:

* ``n_dropped`` — scans the queue had no room for (``maxlen`` reached: the
  oldest goes);
* ``n_lost`` — scans the publisher sent that never arrived: gaps in the DDS
  publication sequence numbers (counted only while exactly one publisher
  is matched: sequence numbers are per publisher).

One :class:`threading.Condition`, :attr:`ScanQueue.cv`, guards the queue
and whatever else the node's callbacks and thread share (odometry, poses).
No ROS import here.

Examples
--------
>>> q = ScanQueue(maxlen=2)
>>> for seq in (1, 2, 3, 6):
...     q.put(f"scan {seq}", seq=seq, publishers=lambda: 1)
>>> list(q.items), q.n_received, q.n_dropped, q.n_lost
(['scan 3', 'scan 6'], 4, 2, 2)
>>> q.new_losses(), q.new_losses()
((2, 2), None)
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Any

__all__ = ["ScanQueue"]


class ScanQueue:
    """FIFO of at most ``maxlen`` items (the oldest dropped when full), with loss counters and a worker.

    Parameters
    ----------
    maxlen : int
        Capacity (at least 1).

    Attributes
    ----------
    items : collections.deque
        The queued items, oldest first (touch only under :attr:`cv`).
    cv : threading.Condition
        Guards the queue; :meth:`put` notifies it.
    n_received, n_dropped, n_lost : int
        Items put; items dropped because the queue was full; items missing
        from the publisher's sequence numbers.
    first_seq : int or None
        Publication sequence number of the first item received.
    """

    def __init__(self, maxlen: int) -> None:
        self.maxlen = max(1, int(maxlen))
        self.items: deque = deque()
        self.cv = threading.Condition()
        self.n_received = 0
        self.n_dropped = 0
        self.n_lost = 0
        self.first_seq: int | None = None
        self._last_seq: int | None = None
        self._reported = (0, 0)
        self._stop = False
        self._thread: threading.Thread | None = None

    def __len__(self) -> int:
        return len(self.items)

    # ------------------------------------------------------------ producer side (callbacks)
    def put(self, item: Any, seq: int | None = None, publishers: Callable[[], int] | None = None) -> None:
        """Append ``item`` (dropping the oldest when full), count a gap before ``seq``, notify the worker.

        ``seq`` is the message's ``publication_sequence_number`` (``None`` or
        0: unknown, nothing counted); ``publishers()`` returns the number of
        matched publishers, asked only when there is a gap (default: one).
        """
        with self.cv:
            self.n_received += 1
            if seq:
                self._count_gap(int(seq), publishers)
            if len(self.items) >= self.maxlen:
                self.items.popleft()
                self.n_dropped += 1
            self.items.append(item)
            self.cv.notify()

    def _count_gap(self, seq: int, publishers: Callable[[], int] | None) -> None:
        if self.first_seq is None:
            self.first_seq = seq
        if self._last_seq is not None and seq > self._last_seq + 1:
            if publishers is None or publishers() == 1:
                self.n_lost += seq - self._last_seq - 1
        self._last_seq = seq

    def notify(self) -> None:
        """Wake the worker (e.g. a pose arrived or a time-out may have expired)."""
        with self.cv:
            self.cv.notify()

    def new_losses(self) -> tuple[int, int] | None:
        """``(n_dropped, n_lost)`` when they changed since the last call that returned them, else None."""
        with self.cv:
            lost = (self.n_dropped, self.n_lost)
            if lost == self._reported:
                return None
            self._reported = lost
            return lost

    def loss_text(self, topic: str, lost: tuple[int, int]) -> str:
        """The warning for ``lost = (n_dropped, n_lost)`` on ``topic``."""
        return (
            f"{topic}: {lost[0]} scan(s) dropped by the node (queue of {self.maxlen} full) and "
            f"{lost[1]} lost on the way, of {self.n_received + lost[1]}"
        )

    # ------------------------------------------------------------ consumer side (the worker thread)
    def start(self, name: str, take: Callable[[], Any], work: Callable[[Any], None]) -> None:
        """Run the worker thread ``name``: ``job = take()`` under :attr:`cv`, then ``work(job)`` outside it.

        ``take`` returns None while nothing is ready (the worker then waits
        for a notification, at most 0.1 s, and asks again); it pops what it
        returns from :attr:`items`.
        """

        def run() -> None:
            while True:
                with self.cv:
                    if self._stop:
                        return
                    job = take()
                    if job is None:
                        self.cv.wait(timeout=0.1)
                        continue
                work(job)

        self._thread = threading.Thread(target=run, name=name, daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the worker after its current job (idempotent)."""
        with self.cv:
            self._stop = True
            self.cv.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=timeout)
