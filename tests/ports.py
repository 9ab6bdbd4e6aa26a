"""Ports for the services the tests start (the lab, Slurm's daemons).

A port the kernel hands out for port 0 lies in its ephemeral range, which it also gives to
outgoing connections at any moment: between the check and the service's bind another process
may take it. These lie below that range (Linux: 32768-60999) and apart for each xdist worker, so
a port found free here stays free until its service binds it.
"""

from __future__ import annotations

import os
import random
import socket

FIRST = 20000  # the ports below the kernel's ephemeral range the tests use
PER_WORKER = 500
_given: set[int] = set()


def free_port() -> int:
    """A port on 127.0.0.1 that nothing holds now, never the same twice in one process."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:]
    low = FIRST + PER_WORKER * ((int(worker) if worker.isdigit() else 0) % 24)
    for port in random.sample(range(low, low + PER_WORKER), PER_WORKER):
        if port in _given:
            continue
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _given.add(port)
        return port
    raise RuntimeError(f"no free port in {low}-{low + PER_WORKER - 1}")
