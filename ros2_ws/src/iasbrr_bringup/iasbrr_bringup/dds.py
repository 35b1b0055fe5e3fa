# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
DDS environment hygiene: keep ROS 2 traffic on this host, one domain per run.

ROS-free on purpose (no rclpy, no *_msgs): tests, scripts and CI use it to
build the environment *before* any ROS process starts.

Why ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` and not ``LOCALHOST``:
with ``LOCALHOST`` Jazzy's rmw_fastrtps appends its own unrestricted UDPv4
transport to the XML profile's transports, so every process also opens sender
sockets on 0.0.0.0 and on each non-loopback address. ``SYSTEM_DEFAULT`` makes
the rmw leave transports and discovery to the Fast DDS profile
(config/fastdds_localhost.xml), which allows only SHM and UDPv4 on 127.0.0.1
with unicast discovery. The profile is therefore mandatory: localhost_env()
raises if it cannot be found (a missing profile with SYSTEM_DEFAULT would mean
Fast DDS defaults: all interfaces plus multicast).

Several hosts: network_env() writes a generated profile (network_profile_xml()) of the same
kind for one network interface: UDPv4 only (no shared memory, so two hosts that happen to
share /dev/shm, such as network namespaces of one machine, still talk over the network and a
cut cable is a real cut), the interface's address as the only allowed interface and locator,
unicast initial peers on every host of the team, no multicast.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import socket
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

PACKAGE = 'iasbrr_bringup'
PROFILE_NAME = 'fastdds_localhost.xml'

# Domain ids 10..101: 0 (the default) and the low ids people use by hand are
# avoided, and with the RTPS port formula (7400 + 250*id + ...) every id <= 101
# keeps DDS ports below Linux' ephemeral range (32768-60999), so a random
# ephemeral socket can never sit on a port a participant needs.
DOMAIN_ID_MIN = 10
DOMAIN_ID_MAX = 101
# The largest id a user may choose: with the RTPS port formula every port of domain 232 is
# still below 65536 (Fast DDS refuses 233 and above: "Calculated port number is too high").
DOMAIN_ID_LIMIT = 232

# Variables that would override or fight the profile; removed from the env.
_CONFLICTING = (
    'ROS_LOCALHOST_ONLY',        # deprecated in Jazzy, replaced by the range
    'ROS_STATIC_PEERS',
    'ROS_DISCOVERY_SERVER',
    'ROS_SUPER_CLIENT',
    'FASTDDS_BUILTIN_TRANSPORTS',
    'CYCLONEDDS_URI',
)
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')

_held_locks: dict[int, int] = {}  # domain id -> fd of the lock file we hold


def _candidate_profile_paths() -> list[Path]:
    here = Path(__file__).resolve().parent
    cands = [here.parent / 'config' / PROFILE_NAME]  # source tree / develop mode
    # Installed layout: <prefix>/lib/pythonX.Y/site-packages/iasbrr_bringup/dds.py
    # next to <prefix>/share/iasbrr_bringup/config/.
    for parent in here.parents:
        cands.append(parent / 'share' / PACKAGE / 'config' / PROFILE_NAME)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            cands.append(Path(prefix) / 'share' / PACKAGE / 'config' / PROFILE_NAME)
    return cands


def fastdds_profile_path() -> Path:
    """Path of the loopback-only Fast DDS profile (source tree or installed share)."""
    for cand in _candidate_profile_paths():
        if cand.is_file():
            return cand
    return Path(__file__).resolve().parent.parent / 'config' / PROFILE_NAME


def _span() -> int:
    return DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1


def _port_free(domain_id: int) -> bool:
    """Return True if participant 0's discovery port of this domain is free on 127.0.0.1."""
    port = 7400 + 250 * domain_id + 10
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(('127.0.0.1', port))
        except OSError:
            return False
    return True


def _try_lock(domain_id: int) -> bool:
    """
    Hold an exclusive lock on a per-domain file for the rest of this process.

    Return False when the domain is taken, by another process or already by this one.
    """
    if domain_id in _held_locks:
        return False
    import fcntl  # POSIX only; imported lazily

    path = Path(tempfile.gettempdir()) / f'iasbrr_ros_domain_{domain_id}.lock'
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    _held_locks[domain_id] = fd
    return True


def unique_domain_id(seed: str | None = None) -> int:
    """
    Return a ROS domain id in [DOMAIN_ID_MIN, DOMAIN_ID_MAX].

    With ``seed``: a pure function of the seed (no locks, no probing).
    Without: starts from a pid+time hash and takes the first id whose lock file
    (``$TMPDIR/iasbrr_ros_domain_<id>.lock``, held until this process exits) is
    free and whose discovery port is unused, so concurrent test sessions on one
    host never share a domain.
    """
    if seed is not None:
        digest = hashlib.sha256(seed.encode()).digest()
        return DOMAIN_ID_MIN + int.from_bytes(digest[:8], 'big') % _span()
    digest = hashlib.sha256(f'{os.getpid()}:{time.time_ns()}'.encode()).digest()
    start = int.from_bytes(digest[:8], 'big') % _span()
    for k in range(_span()):
        dom = DOMAIN_ID_MIN + (start + k) % _span()
        if _port_free(dom) and _try_lock(dom):
            return dom
    return DOMAIN_ID_MIN + start  # everything busy: best effort


def check_domain_id(value: int | str, what: str = '--domain-id') -> int:
    """``value`` as a ROS domain id (0..DOMAIN_ID_LIMIT); ValueError naming ``what``."""
    try:
        domain = int(str(value).strip())
    except ValueError:
        raise ValueError(
            f'{what}: must be an integer 0-{DOMAIN_ID_LIMIT}, got {value!r}') from None
    if not 0 <= domain <= DOMAIN_ID_LIMIT:
        raise ValueError(f'{what}: must be 0-{DOMAIN_ID_LIMIT} (DDS ports above 65535 '
                         f'otherwise), got {domain}')
    return domain


def user_domain_id(explicit: int | None, base: Mapping[str, str] | None = None) -> int | None:
    """
    Return the domain the user chose, or None.

    ``explicit`` (``--domain-id``) wins over ``ROS_DOMAIN_ID`` of ``base`` (default os.environ);
    None when neither is set (then pick a free one).
    """
    if explicit is not None:
        return check_domain_id(explicit)
    text = (os.environ if base is None else base).get('ROS_DOMAIN_ID', '').strip()
    return check_domain_id(text, 'ROS_DOMAIN_ID') if text else None


# What a stock ROS 2 shell on this host needs to join a run: the run's domain and the same
# discovery (these variables of the run's environment; the rest is the shell's own).
WATCH_VARS = ('ROS_DOMAIN_ID', 'RMW_IMPLEMENTATION', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
              'FASTRTPS_DEFAULT_PROFILES_FILE')


def watch_command(env: Mapping[str, str]) -> str:
    """
    Return the line to paste into another shell to watch a run that uses ``env``.

    In a shell with a sourced ROS 2 Jazzy: ``export`` of the domain, the rmw and the run's Fast
    DDS profile, so that ``ros2 topic list`` there discovers the nodes over loopback only, as
    they do.
    """
    import shlex
    return 'export ' + ' '.join(f'{key}={shlex.quote(env[key])}'
                                for key in WATCH_VARS if env.get(key))


def localhost_env(
    domain_id: int | None = None,
    base: Mapping[str, str] | None = None,
    wide_discovery: bool = False,
) -> dict[str, str]:
    """
    Copy of ``base`` (default os.environ) set up for host-local ROS 2 traffic.

    ``wide_discovery=True`` gives plain Jazzy SUBNET discovery without the
    profile (for talking to other machines on purpose).
    """
    env = dict(os.environ if base is None else base)
    for key in _CONFLICTING + _PROFILE_VARS:
        env.pop(key, None)
    if domain_id is None:
        domain_id = unique_domain_id()
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    if wide_discovery:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        return env
    profile = fastdds_profile_path()
    if not profile.is_file():
        raise FileNotFoundError(f'Fast DDS profile not found: {profile}')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'  # see module docstring
    for key in _PROFILE_VARS:
        env[key] = str(profile)
    return env


def apply_localhost_env(domain_id: int | None = None,
                        wide_discovery: bool = False) -> dict[str, str]:
    """Apply localhost_env() to os.environ in place; returns the resulting dict."""
    env = localhost_env(domain_id, wide_discovery=wide_discovery)
    for key in _CONFLICTING + _PROFILE_VARS:
        os.environ.pop(key, None)
    os.environ.update(env)
    return env


# Participant liveliness on a network (Fast DDS defaults, written out so they are on record):
# a participant unheard of for LEASE_S is dropped with its endpoints; each one announces
# itself every ANNOUNCE_S (also to the initial peers it has not discovered), so after a cut
# longer than the lease the hosts find each other again within about ANNOUNCE_S.
LEASE_S = 20
ANNOUNCE_S = 1
SEND_BUFFER = 4 * 1024 * 1024       # bytes; see the comment in network_profile_xml()


def _address(text: str, what: str) -> str:
    try:
        addr = ipaddress.IPv4Address(text.strip())
    except ValueError:
        raise ValueError(f"{what}: not an IPv4 address: {text!r}") from None
    if addr.is_multicast or addr.is_unspecified:
        raise ValueError(f"{what}: need a unicast host address, got {text!r}")
    return str(addr)


def _endpoint_profiles_xml() -> str:
    """
    Return the writer and reader profiles of the localhost profile.

    Their repair timing is one fact, kept in config/fastdds_localhost.xml.
    """
    text = fastdds_profile_path().read_text()
    end = text.index("</data_reader>") + len("</data_reader>")
    return text[text.index("<data_writer"):end]


def network_profile_xml(interface: str, peers: list[str] | tuple[str, ...] = ()) -> str:
    """
    Return the Fast DDS 2.14 profile for a team spread over hosts.

    UDPv4 on ``interface`` only (no SHM, no multicast), discovery by unicast to ``interface`` and
    every address of ``peers`` (the other hosts), lease LEASE_S, announcements every ANNOUNCE_S;
    the writer and reader timing of the localhost profile.
    """
    own = _address(interface, "--interface")
    hosts = [own] + [a for a in dict.fromkeys(_address(p, "--peers") for p in peers) if a != own]

    def locator(addr: str, indent: str) -> str:
        return (f"{indent}<locator><udpv4><address>{addr}</address></udpv4></locator>")

    peers_xml = "\n".join(locator(a, "            ") for a in hosts)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- Generated by iasbrr_bringup.dds.network_profile_xml(): DDS on {own} only (UDPv4, no
     shared memory, no multicast); initial peers {', '.join(hosts)}. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>iasbrr_udp_network</transport_id>
        <type>UDPv4</type>
        <!-- A cut cable must not stall the nodes: while the kernel tries to resolve the
             unreachable hosts' addresses it holds their datagrams (up to
             net.ipv4.neigh.*.unres_qlen_bytes, 208 KiB, each) against the sending socket's
             buffer; with the default buffer (208 KiB) and blocking sends, Fast DDS then blocks
             in sendto() and the host's own plant and controller stop talking. A larger buffer
             (capped by net.core.wmem_max) and non-blocking sends (a full buffer loses the
             datagram, as UDP may) keep the host's own loop running. -->
        <sendBufferSize>{SEND_BUFFER}</sendBufferSize>
        <non_blocking_send>true</non_blocking_send>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="{own}"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="iasbrr_network_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>iasbrr_udp_network</transport_id>
        </userTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>{LEASE_S}</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>{ANNOUNCE_S}</sec><nanosec>0</nanosec></leaseAnnouncement>
            <initialAnnouncements>
              <count>40</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
{locator(own, "            ")}
          </metatrafficUnicastLocatorList>
          <initialPeersList>
{peers_xml}
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
{locator(own, "          ")}
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
    {_endpoint_profiles_xml()}
  </profiles>
</dds>
"""


def network_env(domain_id: int, interface: str, peers: list[str] | tuple[str, ...],
                profile_path: str | Path, base: Mapping[str, str] | None = None
                ) -> dict[str, str]:
    """
    Return the environment for the nodes of one host of a multi-host team.

    Writes network_profile_xml(interface, peers) to ``profile_path`` and points Fast DDS at it
    (``SYSTEM_DEFAULT`` discovery range, as with the localhost profile).
    """
    xml = network_profile_xml(interface, peers)
    path = Path(profile_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(xml)
    env = localhost_env(domain_id, base=base)      # SYSTEM_DEFAULT range; profile replaced
    for key in _PROFILE_VARS:
        env[key] = str(path)
    return env
