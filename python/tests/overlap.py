"""Two Python threads stepping two batches, to show that the GIL is released while Rust
steps.

Thread A makes long calls into Rust and records each call's start and end; thread B makes
short calls in a loop and records the time after each. If the GIL were held during A's
call, B could not run any Python code (not even reading the clock) until A's call
returned, so none of B's timestamps could fall in the middle of A's calls.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable


@dataclass
class Overlap:
    """What the two threads recorded."""

    windows: list[tuple[float, float]] = field(default_factory=list)
    """Thread A's calls, `(start, end)` (s, `time.perf_counter`)."""
    b_times: list[float] = field(default_factory=list)
    """The time after each of thread B's calls."""

    def inside(self) -> int:
        """B's records in the middle half of one of A's calls."""
        return sum(
            1
            for start, end in self.windows
            for t in self.b_times
            if start + 0.25 * (end - start) < t < end - 0.25 * (end - start)
        )


def step_in_two_threads(
    long_call: Callable[[], object],
    short_call: Callable[[], object],
    *,
    long_for_s: float = 0.0,
) -> Overlap:
    """Runs `long_call` in thread A (once, or again until `long_for_s` seconds have passed)
    and `short_call` in a loop in thread B while A runs (A starts once B has), with a short
    switch interval: with the GIL held, B could run at most that long (plus one of its own
    calls) after A read the clock and before A entered Rust. An exception in either thread
    is raised here."""
    out = Overlap()
    errors: list[BaseException] = []
    a_done = threading.Event()
    b_started = threading.Event()

    def run_a() -> None:
        try:
            b_started.wait(5.0)
            deadline = time.perf_counter() + long_for_s
            while True:
                start = time.perf_counter()
                long_call()
                out.windows.append((start, time.perf_counter()))
                if time.perf_counter() >= deadline:
                    break
        except BaseException as e:  # re-raised in the calling thread
            errors.append(e)
        finally:
            a_done.set()

    def run_b() -> None:
        b_started.set()
        try:
            while not a_done.is_set():
                short_call()
                out.b_times.append(time.perf_counter())
        except BaseException as e:  # re-raised in the calling thread
            errors.append(e)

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
    if errors:
        raise errors[0]
    return out
