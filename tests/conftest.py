"""Session-wide DDS isolation: loopback-only Fast DDS profile + a unique ROS domain.

Applied to os.environ at import time, i.e. before any test (or anything a test
spawns) can create a DDS participant. scripts/test.sh exports
IASBRR_ROS_DOMAIN_ID so that pytest and whatever test.sh starts share a domain.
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
