#!/usr/bin/env bash
# Run the whole test suite with the project venv. Extra args go to pytest.
# DDS isolation (loopback-only Fast DDS profile, unique ROS_DOMAIN_ID) is applied
# by tests/conftest.py via iasbrr_bringup.dds; the same env is exported here for
# anything this script might start outside pytest.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VPY="$ROOT/.venv/bin/python"
if [ ! -x "$VPY" ]; then
    echo "test.sh: error: $ROOT/.venv is missing. Run: bash $ROOT/scripts/setup.sh" >&2
    exit 2
fi

# Export the localhost DDS env (eval of shell-quoted KEY=VALUE lines).
eval "$(cd / && "$VPY" - <<'PY'
import shlex
from iasbrr_bringup.dds import localhost_env, unique_domain_id
env = localhost_env(unique_domain_id())
print(f'export IASBRR_ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}')  # conftest reuses it
for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION',
          'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
    print(f'export {k}={shlex.quote(env[k])}')
PY
)"
unset ROS_LOCALHOST_ONLY ROS_STATIC_PEERS ROS_DISCOVERY_SERVER || true

cd "$ROOT"
# Default target is the whole tests/ dir; if the caller names test paths
# (e.g. tests/test_dds_env.py or tests/x.py::test_y), run just those.
TARGET=("$ROOT/tests")
for a in "$@"; do
    if [[ "$a" != -* ]] && { [ -e "${a%%::*}" ]; }; then TARGET=(); break; fi
done
exec "$VPY" -m pytest -q -rs -c "$ROOT/pytest.ini" "${TARGET[@]}" "$@"
