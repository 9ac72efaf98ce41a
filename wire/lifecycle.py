"""Running a zenoh service process until SIGTERM or SIGINT, and closing its session on every path.

Zenoh callbacks run on non-daemon threads: a session left open keeps the process alive forever,
and atexit runs too late, so the session is closed in a finally block as soon as a signal arrives.
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

import zenoh

from wire.processes import PARENT_ENV
from wire.session import ZenohOptions, open_session

log = logging.getLogger("orch")


def setup_logging(verbose: bool = False) -> None:
    """Logs go to stderr: zenoh writes its own to stdout, which stays free of protocol data."""
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")


def _watch_parent(stop: threading.Event, parent: int) -> None:
    """A child in its own session is not signalled when its parent dies, but it is re-parented."""
    while not stop.wait(0.5):
        if os.getppid() != parent:
            log.warning("parent process %d is gone; stopping", parent)
            stop.set()


@contextlib.contextmanager
def stop_on_signals(stop: threading.Event) -> Iterator[threading.Event]:
    """Set `stop` on SIGTERM or SIGINT for the duration, or when the orch process that started us dies."""
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    parent = os.environ.get(PARENT_ENV, "")
    if parent.isdigit():
        threading.Thread(target=_watch_parent, args=(stop, int(parent)), daemon=True).start()
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def serve_until_stopped(options: ZenohOptions, start: Callable[[zenoh.Session], Any], ready_message: str) -> None:
    """Open a session, start the service on it, block until a signal, then undeclare and close."""
    stop = threading.Event()
    with stop_on_signals(stop), open_session(options) as session:
        service = start(session)
        try:
            log.info(ready_message)
            while not stop.wait(0.2):
                pass
        finally:
            service.close()
    log.info("stopped")
