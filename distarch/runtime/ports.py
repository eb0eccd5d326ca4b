"""Loopback ports and endpoints for tests, benches and the launcher.

:func:`free_tcp_port` hands out a TCP port that nothing listens on, for a Zenoh peer
that will bind it a moment later. Another process can take the port in between, so
the port is chosen where that is least likely: *below* the kernel's ephemeral range
(``/proc/sys/net/ipv4/ip_local_port_range``, usually 32768-60999). Every outgoing
connection takes its local port from that range, and so does a ``bind`` to port 0;
a port handed out from inside it (the usual "bind to 0, close, hand out" trick) can
be taken by any connection another process opens before the peer binds it, and the
peer then fails with "Address already in use". No port is handed out twice by one
process (a random choice could repeat; the kernel's could too).

Where the range cannot be read, or leaves no room below it, the kernel chooses
(bind to port 0), as before. A launcher that hands each host its port explicitly is
still easier to debug than one relying on multicast scouting.
"""

from __future__ import annotations

import errno
import random
import socket
import threading
from pathlib import Path

__all__ = ["free_tcp_port", "loopback_endpoint"]

LOOPBACK = "127.0.0.1"
#: The lowest port handed out below the ephemeral range (clear of the well-known and
#: of most registered services' defaults).
LOWEST = 20000
_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
_ATTEMPTS = 200

_lock = threading.Lock()
_handed_out: set[int] = set()
_random = random.SystemRandom()


def _pool() -> range | None:
    """The ports below the ephemeral range, or None (unknown, or no room)."""
    try:
        first = int(_RANGE_FILE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    if first - LOWEST < 1000:
        return None
    return range(LOWEST, first)


def _bindable(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            if e.errno in (errno.EADDRINUSE, errno.EACCES):
                return False
            raise
    return True


def free_tcp_port(host: str = LOOPBACK) -> int:
    """Return a TCP port on *host* that was free a moment ago and that this process
    has not handed out before (see the module's docstring for where it comes from)."""
    pool = _pool()
    with _lock:
        if pool is not None:
            for _ in range(_ATTEMPTS):
                port = _random.choice(pool)
                if port not in _handed_out and _bindable(host, port):
                    _handed_out.add(port)
                    return port
        for _ in range(_ATTEMPTS):
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                s.bind((host, 0))
                got: int = s.getsockname()[1]
            if got not in _handed_out:
                _handed_out.add(got)
                return got
    raise OSError(errno.EADDRINUSE, f"no free TCP port found on {host}")


def loopback_endpoint(port: int | None = None) -> str:
    """Zenoh endpoint ``tcp/127.0.0.1:PORT`` (a free port if *port* is None)."""
    if port is None:
        port = free_tcp_port()
    if not 0 < port < 65536:
        raise ValueError(f"port {port} is out of range 1..65535")
    return f"tcp/{LOOPBACK}:{port}"
