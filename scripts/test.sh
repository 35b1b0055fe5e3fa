#!/usr/bin/env bash
# Run the whole test suite with the project venv. Extra args go to pytest.
#   scripts/test.sh [--busy] [pytest args]   (--busy: beside scripts/busy_load.py)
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
# The DDS environment (localhost-only profile, unique domain) is applied by tests/conftest.py
# inside the pytest process, which holds the domain's lock for the whole session: a domain id
# picked here, in a process that exits at once, could be picked again by a concurrent session.
unset ROS_LOCALHOST_ONLY ROS_STATIC_PEERS ROS_DISCOVERY_SERVER || true

cd "$ROOT"
# --busy: run the suite beside scripts/busy_load.py (two CPU hogs, disk writes, process churn:
# what a package build beside the suite does), stopped by its PID when the suite ends.
ARGS=()
BUSY=0
for a in "$@"; do
    if [ "$a" = "--busy" ]; then BUSY=1; else ARGS+=("$a"); fi
done
set -- ${ARGS[@]+"${ARGS[@]}"}
if [ "$BUSY" = 1 ]; then
    "$VPY" "$ROOT/scripts/busy_load.py" &
    LOAD_PID=$!
    trap 'kill "$LOAD_PID" 2>/dev/null; wait "$LOAD_PID" 2>/dev/null' EXIT
fi
# Default target is the whole tests/ dir; if the caller names test paths
# (e.g. tests/test_dds_env.py or tests/x.py::test_y), run just those.
TARGET=("$ROOT/tests")
for a in "$@"; do
    if [[ "$a" != -* ]] && { [ -e "${a%%::*}" ]; }; then TARGET=(); break; fi
done
if [ "$BUSY" = 1 ]; then
    rc=0
    "$VPY" -m pytest -q -rs --durations=20 -c "$ROOT/pytest.ini" ${TARGET[@]+"${TARGET[@]}"} "$@" || rc=$?
    exit "$rc"
fi
exec "$VPY" -m pytest -q -rs --durations=20 -c "$ROOT/pytest.ini" ${TARGET[@]+"${TARGET[@]}"} "$@"
