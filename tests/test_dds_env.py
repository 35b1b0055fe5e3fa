"""DDS hygiene: env contents, domain ids, the Fast DDS profile, and a real
cross-process pub/sub whose UDP sockets must all be bound to loopback."""
import os
import signal
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from iasbrr_bringup import dds

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def test_localhost_env_contents():
    base = {'PATH': '/bin', 'ROS_LOCALHOST_ONLY': '1', 'ROS_STATIC_PEERS': 'x',
            'FASTRTPS_DEFAULT_PROFILES_FILE': '/nope.xml'}
    env = dds.localhost_env(42, base=base)
    profile = str(dds.fastdds_profile_path())
    assert env['PATH'] == '/bin' and base['ROS_LOCALHOST_ONLY'] == '1'  # copy, base untouched
    assert env['ROS_DOMAIN_ID'] == '42'
    assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    # SYSTEM_DEFAULT, not LOCALHOST: see iasbrr_bringup/dds.py docstring.
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == env['FASTDDS_DEFAULT_PROFILES_FILE'] == profile
    assert 'ROS_LOCALHOST_ONLY' not in env and 'ROS_STATIC_PEERS' not in env

    wide = dds.localhost_env(7, base=base, wide_discovery=True)
    assert wide['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert ('FASTRTPS_DEFAULT_PROFILES_FILE' not in wide
            and 'FASTDDS_DEFAULT_PROFILES_FILE' not in wide)

    assert (dds.DOMAIN_ID_MIN <= int(dds.localhost_env(base={})['ROS_DOMAIN_ID'])
            <= dds.DOMAIN_ID_MAX)


def test_session_env_applied(ros_env):
    for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
              'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        assert os.environ[k] == ros_env[k]
    assert 'ROS_LOCALHOST_ONLY' not in os.environ


def test_unique_domain_id():
    ids = {dds.unique_domain_id() for _ in range(5)}
    assert all(dds.DOMAIN_ID_MIN <= i <= dds.DOMAIN_ID_MAX and i != 0 for i in ids)
    assert len(ids) == 5  # each call locks its id for the life of this process
    assert dds.unique_domain_id('abc') == dds.unique_domain_id('abc')
    seeded = {dds.unique_domain_id(f's{i}') for i in range(50)}
    assert all(dds.DOMAIN_ID_MIN <= i <= dds.DOMAIN_ID_MAX for i in seeded) and len(seeded) > 10


def test_other_process_gets_other_domain(ros_env):
    code = 'from iasbrr_bringup.dds import unique_domain_id; print(unique_domain_id())'
    other = int(subprocess.check_output([sys.executable, '-c', code], text=True))
    assert other != int(ros_env['ROS_DOMAIN_ID'])


def test_profile_xml():
    path = dds.fastdds_profile_path()
    assert path.is_file()
    root = ET.parse(path).getroot()
    parts = root.findall(f'{NS}profiles/{NS}participant')
    assert len(parts) == 1 and parts[0].get('is_default_profile') == 'true'
    rtps = parts[0].find(f'{NS}rtps')
    assert rtps.findtext(f'{NS}useBuiltinTransports') == 'false'
    ids = [e.text for e in rtps.findall(f'{NS}userTransports/{NS}transport_id')]
    descs = {d.findtext(f'{NS}transport_id'): d
             for d in root.findall(f'{NS}profiles/{NS}transport_descriptors/'
                                   f'{NS}transport_descriptor')}
    assert sorted(ids) == sorted(descs)
    kinds = {descs[i].findtext(f'{NS}type') for i in ids}
    assert kinds == {'SHM', 'UDPv4'}
    udp = next(d for d in descs.values() if d.findtext(f'{NS}type') == 'UDPv4')
    assert [i.get('name')
            for i in udp.findall(f'{NS}interfaces/{NS}allowlist/{NS}interface')] == ['127.0.0.1']
    builtin = rtps.find(f'{NS}builtin')
    assert builtin.find(f'{NS}metatrafficMulticastLocatorList') is None
    for lst in ('metatrafficUnicastLocatorList', 'initialPeersList'):
        addrs = [a.text for a in builtin.findall(f'{NS}{lst}/{NS}locator/{NS}udpv4/{NS}address')]
        assert addrs == ['127.0.0.1'], lst


# ---------------------------------------------------------------- cross-process

PUB = r'''
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('iasbrr_dds_probe_pub')
pub = node.create_publisher(String, 'iasbrr_dds_probe', 10)
print('READY', flush=True)
i = 0
try:
    while rclpy.ok():
        pub.publish(String(data=f'probe {i}')); i += 1
        rclpy.spin_once(node, timeout_sec=0.05)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''

SUB = r'''
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('iasbrr_dds_probe_sub')
got = []
node.create_subscription(String, 'iasbrr_dds_probe', lambda m: got.append(m.data), 10)
t0 = time.monotonic()
while not got and time.monotonic() - t0 < float(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
print('GOT ' + got[0] if got else 'TIMEOUT', flush=True)
try:
    while rclpy.ok():  # stay alive (sockets open) until the test stops us
        rclpy.spin_once(node, timeout_sec=0.05)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''


def _socket_inodes(pid):
    out = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            link = os.readlink(f'/proc/{pid}/fd/{fd}')
        except OSError:
            continue
        if link.startswith('socket:['):
            out.add(link[8:-1])
    return out


def _udp_table():
    rows = {}
    for fn, fam in (('/proc/net/udp', socket.AF_INET), ('/proc/net/udp6', socket.AF_INET6)):
        if not os.path.exists(fn):
            continue
        with open(fn) as fh:
            for line in fh.readlines()[1:]:
                f = line.split()
                hexaddr, hexport = f[1].split(':')
                raw = bytes.fromhex(hexaddr)
                # kernel prints each 32-bit word in host (little-endian) order
                raw = b''.join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
                rows[f[9]] = (socket.inet_ntop(fam, raw), int(hexport, 16))
    return rows


def _stop(proc):
    """Stop one child by its PID (SIGINT first, so Fast DDS cleans up /dev/shm); return stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _out, err = proc.communicate(timeout=10)
    return err


@pytest.mark.skipif(not os.path.isdir('/proc/net'), reason='needs Linux /proc')
def test_pubsub_across_processes_stays_on_loopback(ros_env):
    procs = []
    try:
        pub = subprocess.Popen([sys.executable, '-c', PUB], env=ros_env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(pub)
        sub = subprocess.Popen([sys.executable, '-c', SUB, '20'], env=ros_env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(sub)
        line = sub.stdout.readline().strip()
        assert line.startswith('GOT probe'), f'no message received: {line!r}'
        assert pub.poll() is None and sub.poll() is None

        time.sleep(0.5)  # let both participants finish opening their channels
        table = _udp_table()
        bound = {p.pid: sorted(table[i] for i in _socket_inodes(p.pid) if i in table)
                 for p in procs}
        for pid, socks in bound.items():
            assert socks, f'pid {pid} has no UDP sockets?'
            bad = [s for s in socks if s[0] not in ('127.0.0.1', '::1')]
            assert not bad, (f'pid {pid} has UDP sockets not bound to loopback: {bad} '
                             f'(all: {socks})')
    finally:
        errs = ''.join(_stop(p) for p in reversed(procs))
    # a broken profile silently falls back to defaults
    assert 'XMLPARSER' not in errs, errs[-2000:]
    for p in procs:
        assert p.returncode is not None
        assert not os.path.exists(f'/proc/{p.pid}') or _is_zombie_or_reused(p.pid)
    # no child of ours is left running
    assert not _children(os.getpid()) & {p.pid for p in procs}


def _is_zombie_or_reused(pid):
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split(')')[-1].split()[0] == 'Z'
    except OSError:
        return True


def _children(pid):
    kids = set()
    for t in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{t}/children') as fh:
                kids |= {int(x) for x in fh.read().split()}
        except OSError:
            pass
    return kids
