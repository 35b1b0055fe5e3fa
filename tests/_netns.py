"""Hosts on a private network, made of Linux network namespaces (test helper, not a test module).

`Network` creates one namespace per host and one holding a bridge, joins every host to the
bridge with a veth pair (the host end inside the host's namespace, the other end inside the
bridge's: the root namespace gets no interface), addresses 10.231.<net>.<i>/24, and removes all
of it, after killing by PID whatever still runs inside its namespaces.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field

IP = shutil.which("ip") or "/usr/sbin/ip"


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([IP, *args], capture_output=True, text=True, check=check, timeout=30)


def netns_unavailable() -> str | None:
    """Why namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "needs root (creates network namespaces)"
    if not os.path.exists(IP):
        return "iproute2 `ip` not found"
    probe = ip("netns", "list", check=False)
    if probe.returncode != 0:
        return f"`ip netns` unavailable: {probe.stderr.strip()}"
    return None


@dataclass
class Network:
    tag: str                            # unique per session: names of namespaces
    hosts: list[str]                    # host names ("h1", ...)
    net: int = 0                        # 10.231.<net>.0/24
    made: list[str] = field(default_factory=list)   # namespaces created, in order

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    @property
    def bridge_ns(self) -> str:
        return f"{self.tag}-br"

    def address(self, host: str) -> str:
        return f"10.231.{self.net}.{self.hosts.index(host) + 1}"

    def port(self, host: str) -> str:
        """The bridge's end of the host's cable (inside the bridge namespace)."""
        return f"p{self.hosts.index(host) + 1}"

    def create(self) -> None:
        ip("netns", "add", self.bridge_ns)
        self.made.append(self.bridge_ns)
        ip("-n", self.bridge_ns, "link", "add", "br0", "type", "bridge")
        ip("-n", self.bridge_ns, "link", "set", "br0", "up")
        for host in self.hosts:
            ns = self.ns(host)
            ip("netns", "add", ns)
            self.made.append(ns)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", self.port(host),
               "netns", self.bridge_ns)
            ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")
            ip("-n", self.bridge_ns, "link", "set", self.port(host), "master", "br0")
            ip("-n", self.bridge_ns, "link", "set", self.port(host), "up")

    def pids(self, host: str) -> list[int]:
        out = ip("netns", "pids", self.ns(host), check=False).stdout
        return [int(p) for p in out.split()]

    def cut(self, host: str) -> None:
        """Unplug the host's cable at the bridge: its own interface stays up (no carrier), so
        its own nodes still reach each other through its address, as on a real machine."""
        ip("-n", self.bridge_ns, "link", "set", self.port(host), "down")

    def restore(self, host: str) -> None:
        ip("-n", self.bridge_ns, "link", "set", self.port(host), "up")

    def destroy(self) -> None:
        """Kill (by PID) everything still inside our namespaces, then delete them."""
        self.stop_processes()
        for ns in reversed(self.made):
            ip("netns", "del", ns, check=False)
        self.made.clear()

    def stop_processes(self) -> None:
        """SIGTERM, then SIGKILL, every process inside our namespaces (by PID)."""
        for ns in self.made:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                pids = [int(p) for p in ip("netns", "pids", ns, check=False).stdout.split()]
                for pid in pids:
                    try:
                        os.kill(pid, sig)
                    except ProcessLookupError:
                        pass
                deadline = time.monotonic() + 3.0
                while pids and time.monotonic() < deadline:
                    pids = [int(p) for p in ip("netns", "pids", ns, check=False).stdout.split()]
                    time.sleep(0.1)
                if not pids:
                    break

    def leftovers(self) -> list[str]:
        listed = ip("netns", "list", check=False).stdout
        return [line.split()[0] for line in listed.splitlines()
                if line.split() and line.split()[0].startswith(self.tag + "-")]
