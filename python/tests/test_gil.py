"""The GIL is released while Rust steps: two Python threads stepping two batches make
progress together.

The check is about overlap, not speed: thread A makes one long call into Rust while
thread B steps its own batch in short calls and records the time after each
(`overlap.step_in_two_threads`, which says why that shows it).
"""

from __future__ import annotations

import time

from overlap import step_in_two_threads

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
    run = step_in_two_threads(lambda: a.step(steps), lambda: b.step(5))
    [(start, end)] = run.windows
    middle = run.inside()
    assert middle >= 3, (
        f"thread B recorded {middle} steps in the middle half of thread A's "
        f"{end - start:.3f} s call ({len(run.b_times)} in all): the GIL was not released"
    )
    assert b.steps_taken > 0 and a.steps_taken == 20 + steps
