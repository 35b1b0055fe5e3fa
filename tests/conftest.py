"""Session-wide DDS isolation: loopback-only Fast DDS profile + a unique ROS domain.

Applied to os.environ at import time, i.e. before any test (or anything a test
spawns) can create a DDS participant. The pytest process holds the domain's lock
until it exits, so concurrent sessions never share a domain; IASBRR_ROS_DOMAIN_ID
forces a given domain.
"""
import os
import sys

import pytest

from iasbrr_bringup.dds import apply_localhost_env, unique_domain_id

_domain = os.environ.get('IASBRR_ROS_DOMAIN_ID')
ROS_ENV = apply_localhost_env(int(_domain) if _domain else unique_domain_id())
# MuJoCo picks its GL backend at its first import, which in the suite may be a plant test's:
# the renderer's headless default must hold from the start, as the scripts set it.
os.environ.setdefault('MUJOCO_GL', 'egl')


@pytest.fixture(scope='session')
def ros_env() -> dict[str, str]:
    """A copy of the localhost DDS environment (pass as env= to subprocesses)."""
    return dict(ROS_ENV)


@pytest.fixture
def env(ros_env, tmp_path) -> dict[str, str]:
    """The DDS environment for a node subprocess, with its ROS logs in the test's folder."""
    e = dict(ros_env)
    e['ROS_LOG_DIR'] = str(tmp_path / 'roslog')
    e['PYTHONUNBUFFERED'] = '1'
    return e


# --------------------------------------------------------------------------- property tests
# Every hypothesis test runs under one of two profiles. "suite" (the default, scripts/test.sh):
# a fixed, derandomised set of examples, the same on every machine and every run, no example
# database, no shrinking (a failure is reported as drawn, never minimised for minutes), a
# deadline per example. "fuzz" (scripts/fuzz.py sets IASBRR_HYPOTHESIS_PROFILE=fuzz): new random
# examples on every run, FUZZ_FACTOR times as many, and every failure saved as a regression case
# in tests/regressions/ that tests/test_regressions.py replays in the suite.
import resource  # noqa: E402
from pathlib import Path  # noqa: E402

from hypothesis import HealthCheck, Phase, settings  # noqa: E402

from _infra import PROFILE_ENV, save_regression  # noqa: E402

_COMMON = dict(database=None, phases=(Phase.explicit, Phase.generate),
               suppress_health_check=[HealthCheck.too_slow], print_blob=False)
settings.register_profile('suite', derandomize=True, deadline=20_000, **_COMMON)
settings.register_profile('fuzz', derandomize=False, deadline=60_000, **_COMMON)
PROFILE = os.environ.get(PROFILE_ENV, 'suite')
settings.load_profile(PROFILE)

MEMORY_HEADROOM = 2 * 2**30     # bytes a property test may allocate beyond what the process has


def _data_bytes() -> int:
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmData:'):
            return int(line.split()[1]) * 1024
    return 0


@pytest.fixture
def memory_guard():
    """Cap this process's data segment (RLIMIT_DATA) at its present size plus MEMORY_HEADROOM
    for the test: an oversized allocation is a MemoryError of that test, not a machine
    brought down."""
    soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
    cap = _data_bytes() + MEMORY_HEADROOM
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_DATA, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_DATA, (soft, hard))


def pytest_collection_modifyitems(items):
    for item in items:
        test = getattr(item, 'obj', None)
        if getattr(test, 'is_hypothesis_test', False):
            item.fixturenames.append('memory_guard')
            if PROFILE == 'fuzz':
                _record_failures(item, test)


def _record_failures(item, test) -> None:
    """Fuzz: remember the arguments of the last failing example (the one Hypothesis reports)."""
    inner = test.hypothesis.inner_test

    def recorded(*args, **kwargs):
        try:
            return inner(*args, **kwargs)
        except Exception:
            item.stash[_FAILED] = kwargs
            raise

    test.hypothesis.inner_test = recorded


_FAILED = pytest.StashKey[dict]()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if report.when == 'call' and report.failed and _FAILED in item.stash:
        error = call.excinfo.value if call.excinfo else None
        first = (str(error).splitlines() or [type(error).__name__])[0][:300]
        path = save_regression(item.nodeid, item.stash[_FAILED],
                               f'found by scripts/fuzz.py: {type(error).__name__}: {first}')
        report.sections.append(('fuzz', f'saved as regression case {path}'))
    return report


# --------------------------------------------------------------------------- closing lines
# Above pytest's own closing line: how many of the tests run were behavioural (they run the
# product) and how many static (marked ``static``: lint, layout, units, help, metadata), and how
# many realtime tests the machine judgement skipped (tests/_latency.py), so that a run where
# most of them skipped is visible.
_KINDS = pytest.StashKey[tuple[int, int]]()


def pytest_collection_finish(session):
    static = sum(1 for item in session.items if item.get_closest_marker('static'))
    session.config.stash[_KINDS] = (len(session.items) - static, static)


def _machine_skipped(terminalreporter) -> int:
    from _latency import MACHINE_SKIP
    count = 0
    for report in terminalreporter.stats.get('skipped', []):
        longrepr = report.longrepr
        reason = longrepr[2] if isinstance(longrepr, tuple) else str(longrepr)
        count += MACHINE_SKIP in reason
    return count


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    behavioural, static = config.stash.get(_KINDS, (0, 0))
    terminalreporter.write_line(f'{behavioural} behavioural, {static} static tests')
    judged = sys.modules.get('_latency')
    if judged is not None and judged.JUDGED:
        n, skipped = len(judged.JUDGED), _machine_skipped(terminalreporter)
        terminalreporter.write_line(
            f'{n} realtime test{"s" * (n != 1)} judged by the machine, {skipped} skipped (too '
            f'slow or could not keep time; what it cannot excuse was asserted first; reasons '
            f'with -rs)', yellow=bool(skipped))
