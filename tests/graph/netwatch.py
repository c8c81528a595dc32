"""Count DDS (RTPS) packets on network interfaces with a raw packet socket (needs CAP_NET_RAW)."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

ETH_P_ALL = 0x0003


def external_interfaces() -> list[str]:
    """Every interface but loopback."""
    return sorted(p.name for p in Path("/sys/class/net").iterdir() if p.name != "lo")


class RtpsCounter:
    """Counts packets carrying the RTPS magic on the given interfaces while running."""

    def __init__(self, interfaces: list[str]) -> None:
        self.socks = []
        for name in interfaces:
            s = socket.socket(
                socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL)
            )  # PermissionError if not allowed
            s.bind((name, 0))
            s.settimeout(0.1)
            self.socks.append((name, s))
        self.counts = {name: 0 for name in interfaces}
        self.packets = {name: 0 for name in interfaces}
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._loop, args=(n, s), daemon=True) for n, s in self.socks]

    def _loop(self, name: str, s: socket.socket) -> None:
        while not self._stop.is_set():
            try:
                data = s.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            self.packets[name] += 1
            if b"RTPS" in data:
                self.counts[name] += 1

    def __enter__(self) -> RtpsCounter:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2)
        for _, s in self.socks:
            s.close()
