"""Commands that start node processes end like Ctrl-C on SIGTERM too, so that the nodes are stopped on the way out."""
from __future__ import annotations

import signal
from typing import Callable


def run_interruptible(call: Callable[[], int]) -> int:
    """call()'s exit status, or 130 once SIGINT or SIGTERM ended it (its own `finally` stops what it started).

    SIGINT is set explicitly: a process started in the background by a non-interactive shell inherits SIGINT
    ignored, and Python then never raises KeyboardInterrupt (seen: `make test` run from a script with `&` failed the
    interrupt test)."""
    previous = {sig: signal.signal(sig, handler) for sig, handler in
                ((signal.SIGTERM, _raise_interrupt), (signal.SIGINT, signal.default_int_handler))}
    try:
        return call()
    except KeyboardInterrupt:
        print("interrupted: the nodes were stopped", flush=True)
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt
