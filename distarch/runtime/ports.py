"""Loopback ports and endpoints for tests, benches and the launcher.

:func:`free_tcp_port` asks the kernel for an unused port (bind to port 0) and
releases it at once. Another process could take it before Zenoh binds it; on a
test machine that race is rare, and a launcher that hands each host its port
explicitly is still easier to debug than one relying on multicast scouting.
"""

from __future__ import annotations

import socket

__all__ = ["free_tcp_port", "loopback_endpoint"]

LOOPBACK = "127.0.0.1"


def free_tcp_port(host: str = LOOPBACK) -> int:
    """Return a TCP port on *host* that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        port: int = s.getsockname()[1]
        return port


def loopback_endpoint(port: int | None = None) -> str:
    """Zenoh endpoint ``tcp/127.0.0.1:PORT`` (a free port if *port* is None)."""
    if port is None:
        port = free_tcp_port()
    if not 0 < port < 65536:
        raise ValueError(f"port {port} is out of range 1..65535")
    return f"tcp/{LOOPBACK}:{port}"
