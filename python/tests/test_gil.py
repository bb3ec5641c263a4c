"""The GIL is released while Rust steps: two Python threads stepping two batches make
progress together.

The check is about overlap, not speed: thread A makes one long call into Rust while
thread B steps its own batch in short calls and records the time after each. If the GIL
were held during A's call, B could not run any Python code (not even reading the clock)
until A's call returned, so none of B's timestamps could fall in the middle of A's call.
"""

from __future__ import annotations

import sys
import threading
import time

from quadbatch import Sim


def _long_call_steps(sim: Sim, target_s: float) -> int:
    t = time.perf_counter()
    sim.step(20)
    per_step = max((time.perf_counter() - t) / 20, 1e-6)
    return max(20, int(target_s / per_step))


def test_two_threads_step_together() -> None:
    a = Sim(4096)
    b = Sim(64)
    steps = _long_call_steps(a, 0.4)
    a_window: list[float] = []
    b_times: list[float] = []
    a_done = threading.Event()
    b_started = threading.Event()

    def run_a() -> None:
        b_started.wait(5.0)
        start = time.perf_counter()
        a.step(steps)
        a_window.extend([start, time.perf_counter()])
        a_done.set()

    def run_b() -> None:
        b_started.set()
        while not a_done.is_set():
            b.step(5)
            b_times.append(time.perf_counter())

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    try:
        threads = [threading.Thread(target=run_a), threading.Thread(target=run_b)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30.0)
    finally:
        sys.setswitchinterval(interval)
    start, end = a_window
    duration = end - start
    middle = [t for t in b_times if start + 0.25 * duration < t < end - 0.25 * duration]
    assert len(middle) >= 3, (
        f"thread B recorded {len(middle)} steps in the middle half of thread A's "
        f"{duration:.3f} s call ({len(b_times)} in all): the GIL was not released"
    )
    assert b.steps_taken > 0 and a.steps_taken == 20 + steps
