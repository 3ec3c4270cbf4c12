"""The scan queue shared by the icp_odometry and grid_mapper nodes (no ROS needed)."""

from __future__ import annotations

import threading

from lego_slam.ros2.scan_queue import ScanQueue


def test_a_full_queue_drops_the_oldest_and_counts_them():
    q = ScanQueue(maxlen=3)
    for k in range(7):
        q.put(k)
    assert list(q.items) == [4, 5, 6] and len(q) == 3
    assert (q.n_received, q.n_dropped, q.n_lost, q.first_seq) == (7, 4, 0, None)
    assert q.loss_text("/scan", (4, 0)) == (
        "/scan: 4 scan(s) dropped by the node (queue of 3 full) and 0 lost on the way, of 7"
    )


def test_sequence_gaps_are_counted_only_with_one_publisher():
    q = ScanQueue(maxlen=100)
    publishers = [1]
    for seq in (5, 6, 9, 10, 14):  # 7, 8 and 11..13 missing
        q.put(seq, seq=seq, publishers=lambda: publishers[0])
    assert (q.first_seq, q.n_lost, q.n_dropped, q.n_received) == (5, 5, 0, 5)
    publishers[0] = 2  # two publishers: their sequence numbers interleave, a gap means nothing
    q.put(20, seq=20, publishers=lambda: publishers[0])
    assert q.n_lost == 5
    publishers[0] = 1
    q.put(22, seq=22, publishers=lambda: publishers[0])
    q.put(23, seq=0)  # 0 / None: no sequence number, nothing counted
    q.put(24, seq=None)
    assert q.n_lost == 6 and q.n_received == 9 and q.n_dropped == 0


def test_new_losses_reports_each_change_once():
    q = ScanQueue(maxlen=1)
    q.put("a")
    assert q.new_losses() is None  # nothing lost yet
    q.put("b", seq=1)
    q.put("c", seq=3)
    assert q.new_losses() == (2, 1)
    assert q.new_losses() is None
    q.put("d", seq=4)
    assert q.new_losses() == (3, 1)


def test_the_worker_takes_in_order_when_ready_and_stops():
    """``take`` runs under the condition, ``work`` outside it; items wait until ``take`` releases them."""
    q = ScanQueue(maxlen=10)
    gate = {"open": False}
    done: list = []
    finished = threading.Event()

    def take():
        assert q.cv._is_owned()
        if not q.items or not gate["open"]:
            return None
        return q.items.popleft()

    def work(item):
        assert not q.cv._is_owned()
        done.append(item)
        if len(done) == 4:
            finished.set()

    q.start("test_worker", take, work)
    for k in range(4):
        q.put(k)
    assert not finished.wait(0.3) and done == [] and len(q) == 4  # held: not ready
    with q.cv:
        gate["open"] = True
    q.notify()
    assert finished.wait(5.0)
    assert done == [0, 1, 2, 3] and len(q) == 0
    q.stop()
    assert not q._thread.is_alive()
    q.put(9)
    assert done == [0, 1, 2, 3]  # stopped: nothing taken any more
    q.stop()  # idempotent
