"""Free loopback ports for tests that start servers of their own."""

from __future__ import annotations

import socket


def free_ports(n: int, kind: socket.SocketKind = socket.SOCK_DGRAM) -> list[int]:
    """n ports of `kind` (UDP by default, TCP with SOCK_STREAM) free on 127.0.0.1 now (bound
    to port 0 together, so they differ, then released)."""
    socks = [socket.socket(socket.AF_INET, kind) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()
