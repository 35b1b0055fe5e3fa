"""Session-wide DDS isolation: loopback-only Fast DDS profile + a unique ROS domain.

Applied to os.environ at import time, i.e. before any test (or anything a test
spawns) can create a DDS participant. The pytest process holds the domain's lock
until it exits, so concurrent sessions never share a domain; IASBRR_ROS_DOMAIN_ID
forces a given domain.
"""
import os

import pytest

from iasbrr_bringup.dds import apply_localhost_env, unique_domain_id

_domain = os.environ.get('IASBRR_ROS_DOMAIN_ID')
ROS_ENV = apply_localhost_env(int(_domain) if _domain else unique_domain_id())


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
