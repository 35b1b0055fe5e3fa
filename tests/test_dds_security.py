"""DDS security with the PyPI wheels: pinned as unavailable, with the evidence.

The wheels' Fast DDS 2.14.5 and rmw_fastrtps 8.4.3 are built without security. These tests
pin each part of that (so the day the wheels gain security, they fail and say so):

* the libraries carry no builtin security plugin, and the rmw only its "no security" branch;
* rcl honours the ROS_SECURITY_* variables and finds the enclave, and then the rmw refuses
  the node;
* security configured behind the rmw's back, as Fast DDS properties in the XML profile, is
  silently ignored: a process without any credentials reads the "protected" data;
* the launcher refuses ROS_SECURITY_ENABLE=true before it starts a node.

When they fail because security arrived: replace them with a secured talker/listener test
(keystore with enclaves, a credentialed pair exchanges data, an uncredentialed process in the
same domain sees nothing) and wire the enclaves into the launcher (README, "Who may join").
"""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from _infra import ROOT
from iasbrr_bringup import security
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.scenario import load_scenario

GAINED = ('the wheels now support DDS security: replace these pins with a real secured '
          'talker/listener test (see the module docstring)')


@pytest.fixture(scope='module')
def support():
    return security.security_support()


def _enclave(keystore: Path, name: str) -> Path:
    """An enclave directory with the six files rmw_dds_common requires (placeholder
    contents: with these wheels nothing reads them; with security they would be rejected)."""
    d = keystore / 'enclaves' / name.lstrip('/')
    d.mkdir(parents=True)
    for f in security.ENCLAVE_FILES:
        (d / f).write_text(f'placeholder {f}\n')
    return d


def test_wheels_are_built_without_dds_security(support):
    assert support.fastdds_library is not None, 'no libfastrtps/libfastdds in the venv'
    assert support.fastdds_library.name.startswith('libfastrtps.so.2.14'), support
    assert support.have_security_macro == 0, GAINED
    assert support.plugins == dict.fromkeys(security.BUILTIN_PLUGINS, False), GAINED
    assert support.rmw_refuses is True, GAINED
    assert not support.supported
    # OpenSSL is linked all the same: for the TLS option of the TCP transport, not for DDS
    # security (so "it links libssl" proves nothing).
    assert any(n.startswith('libssl') for n in support.tls_libraries), support.tls_libraries
    assert 'HAVE_SECURITY 0' in support.reason()


PROBE = r'''
import json, os, sys
import rclpy
from rclpy.context import Context
out = {}
for case, env in json.loads(sys.argv[1]).items():
    os.environ.update(env)
    ctx = Context()
    try:
        rclpy.init(context=ctx)   # rcl reads ROS_SECURITY_* here and looks for the enclave
    except Exception as exc:
        out[case] = f'init: {type(exc).__name__}: {exc}'
        continue
    try:
        node = rclpy.create_node('iasbrr_security_probe', context=ctx)  # the rmw's participant
        out[case] = 'NODE OK'
        node.destroy_node()
    except Exception as exc:
        out[case] = f'node: {type(exc).__name__}: {exc}'
    finally:
        rclpy.shutdown(context=ctx)
print('RESULT ' + json.dumps(out), flush=True)
'''


def test_rcl_finds_the_enclave_and_the_rmw_refuses(env, tmp_path):
    keystore = tmp_path / 'keystore'
    enclave = _enclave(keystore, '/iasbrr/probe')
    common = {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_KEYSTORE': str(keystore)}
    cases = {
        'enforce': {**common, 'ROS_SECURITY_STRATEGY': 'Enforce',
                    'ROS_SECURITY_ENCLAVE_OVERRIDE': '/iasbrr/probe'},
        'enforce_missing': {**common, 'ROS_SECURITY_STRATEGY': 'Enforce',
                            'ROS_SECURITY_ENCLAVE_OVERRIDE': '/iasbrr/nobody'},
        # Permissive with no enclave: rcl gives up on security and the node runs in the clear.
        'permissive_missing': {**common, 'ROS_SECURITY_STRATEGY': 'Permissive',
                               'ROS_SECURITY_ENCLAVE_OVERRIDE': '/iasbrr/nobody'},
        'permissive': {**common, 'ROS_SECURITY_STRATEGY': 'Permissive',
                       'ROS_SECURITY_ENCLAVE_OVERRIDE': '/iasbrr/probe'},
    }
    proc = subprocess.run([sys.executable, '-c', PROBE, json.dumps(cases)], env=env, text=True,
                          capture_output=True, timeout=60)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith('RESULT ')), None)
    assert proc.returncode == 0 and line, proc.stderr[-3000:]
    got = json.loads(line[len('RESULT '):])
    refusal = "This Fast DDS version doesn't have the security libraries"
    assert got['enforce'].startswith('node: ') and refusal in got['enforce'], (GAINED, got)
    assert got['permissive'].startswith('node: ') and refusal in got['permissive'], (GAINED, got)
    assert f'Found security directory: {enclave}' in proc.stderr  # rcl did its part
    assert got['enforce_missing'].startswith('init: ') and \
        'SECURITY ERROR: directory' in got['enforce_missing'], got['enforce_missing']
    assert got['permissive_missing'] == 'NODE OK', got['permissive_missing']


SECRET_PUB = r'''
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('iasbrr_secured_talker')
pub = node.create_publisher(String, 'iasbrr_security_probe', 10)
print('READY', flush=True)
try:
    while rclpy.ok():
        pub.publish(String(data='formation secret')); rclpy.spin_once(node, timeout_sec=0.05)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
node.destroy_node()
rclpy.try_shutdown()  # destroys the participant: Fast DDS removes its /dev/shm segments
'''

PLAIN_SUB = r'''
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('iasbrr_uncredentialed_listener')
got = []
node.create_subscription(String, 'iasbrr_security_probe', lambda m: got.append(m.data), 10)
t0 = time.monotonic()
while not got and time.monotonic() - t0 < float(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
print('GOT ' + got[0] if got else 'NOTHING', flush=True)
node.destroy_node()
rclpy.shutdown()
'''


def _secured_profile(tmp_path: Path, enclave: Path) -> Path:
    """The loopback profile plus the Fast DDS security properties rmw_fastrtps would set."""
    files = {f: (enclave / f).as_uri() for f in security.ENCLAVE_FILES}
    props = {
        'dds.sec.auth.plugin': 'builtin.PKI-DH',
        'dds.sec.auth.builtin.PKI-DH.identity_ca': files['identity_ca.cert.pem'],
        'dds.sec.auth.builtin.PKI-DH.identity_certificate': files['cert.pem'],
        'dds.sec.auth.builtin.PKI-DH.private_key': files['key.pem'],
        'dds.sec.crypto.plugin': 'builtin.AES-GCM-GMAC',
        'dds.sec.access.plugin': 'builtin.Access-Permissions',
        'dds.sec.access.builtin.Access-Permissions.permissions_ca':
            files['permissions_ca.cert.pem'],
        'dds.sec.access.builtin.Access-Permissions.governance': files['governance.p7s'],
        'dds.sec.access.builtin.Access-Permissions.permissions': files['permissions.p7s'],
    }
    block = ''.join(f'<property><name>{k}</name><value>{v}</value></property>'
                    for k, v in props.items())
    xml = Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']).read_text()  # the loopback profile
    anchor = '      </rtps>\n    </participant>'
    assert xml.count(anchor) == 1
    xml = xml.replace(anchor, f'<propertiesPolicy><properties>{block}</properties>'
                              f'</propertiesPolicy>\n{anchor}')
    out = tmp_path / 'fastdds_secured.xml'
    out.write_text(xml)
    return out


def _stop(proc) -> str:
    """Stop one child by its PID (SIGINT first, so Fast DDS cleans up /dev/shm); its stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _out, err = proc.communicate(timeout=10)
    return err or ''


def test_security_properties_in_the_profile_are_silently_ignored(env, tmp_path):
    profile = _secured_profile(tmp_path, _enclave(tmp_path / 'keystore', '/iasbrr/talker'))
    secured = dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
                   FASTDDS_DEFAULT_PROFILES_FILE=str(profile))
    procs = []
    try:
        pub = subprocess.Popen([sys.executable, '-c', SECRET_PUB], env=secured, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(pub)
        # With security compiled in, placeholder certificates make participant creation fail.
        assert pub.stdout.readline().strip() == 'READY', (GAINED, _stop(pub)[-2000:])
        sub = subprocess.Popen([sys.executable, '-c', PLAIN_SUB, '15'], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(sub)
        line = sub.stdout.readline().strip()
        # The listener has no credentials and no security at all, and reads the data.
        assert line == 'GOT formation secret', (GAINED, line)
    finally:
        errs = ''.join(_stop(p) for p in reversed(procs))
    assert 'XMLPARSER' not in errs, errs[-2000:]  # the properties were parsed, then ignored
    assert all(p.returncode is not None for p in procs)


def test_launcher_refuses_a_secured_run(monkeypatch, tmp_path, ros_env):
    scenario = load_scenario('p2p')
    domain = int(ros_env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_SECURITY_ENABLE', 'true')
    monkeypatch.setenv('ROS_SECURITY_KEYSTORE', str(tmp_path / 'keystore'))
    with pytest.raises(security.SecurityUnavailable, match='cannot secure DDS: .*HAVE_SECURITY 0'):
        Launch(scenario, tmp_path / 'run', domain_id=domain)
    assert not (tmp_path / 'run' / 'nodes').exists()  # nothing was started
    monkeypatch.setenv('ROS_SECURITY_ENABLE', 'false')  # rcl wants exactly "true"
    Launch(scenario, tmp_path / 'run', domain_id=domain)


def test_launch_formation_refuses_in_one_line(env, tmp_path):
    e = dict(env, ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY='Enforce',
             ROS_SECURITY_KEYSTORE=str(tmp_path / 'keystore'))
    proc = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'launch_formation.py'), 'p2p',
                           '--out', str(tmp_path / 'run')], env=e, text=True,
                          capture_output=True, timeout=60)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: ROS_SECURITY_ENABLE=true'), lines
    assert not (tmp_path / 'run' / 'nodes').exists()
