"""Waiting for an event, not for a time: a condition polled until it holds. The limit only keeps a broken command
from hanging the suite; a verdict never depends on how long the event took."""

import time


def wait_until(condition, what: str, limit: float = 300.0, every: float = 0.01):
    """Poll ``condition()`` until it returns a true value, and return that value; AssertionError naming ``what``
    when it has not happened within ``limit`` seconds."""
    deadline = time.monotonic() + limit
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not seen within {limit:g} s")
        time.sleep(every)
