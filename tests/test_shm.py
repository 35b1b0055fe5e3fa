"""Shared-memory segments of dead Fast DDS processes (`iasbrr_bringup.shm`): only segments
whose lock nobody holds, and that are not brand new, are removed."""

import os
import subprocess
import sys
import time

from iasbrr_bringup.shm import Cleaned, clean_dead_segments, dead_segments

from _infra import ROOT

HOLD = """
import fcntl, sys, time
f = open(sys.argv[1], "ab")
fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
print("locked", flush=True)
time.sleep(60)
"""


def _segment(folder, name: str, size: int, age_s: float):
    seg, lock = folder / name, folder / f"{name}_el"
    seg.write_bytes(b"\0" * size)
    lock.write_bytes(b"")
    then = time.time() - age_s
    os.utime(lock, (then, then))
    return seg, lock


def test_only_unheld_old_segments_go(tmp_path):
    live = _segment(tmp_path, "fastrtps_0123456789abcdef", 100, 60)
    dead = _segment(tmp_path, "fastrtps_fedcba9876543210", 300, 60)
    young = _segment(tmp_path, "fastrtps_00000000000000aa", 50, -30)  # just made (clock: future)
    others = [tmp_path / n for n in ("fastrtps_port7011", "fastrtps_port7011_el",
                                     "sem.fastrtps_port7011_mutex", "lttng-ust-wait-6")]
    for path in others:
        path.write_bytes(b"x")
    owner = subprocess.Popen([sys.executable, "-c", HOLD, str(live[1])], stdout=subprocess.PIPE,
                             text=True)
    try:
        assert owner.stdout.readline().strip() == "locked"
        assert dead_segments(tmp_path) == [dead[1]]
        assert clean_dead_segments(tmp_path) == Cleaned(1, 300)
    finally:
        owner.kill()
        owner.wait()
        owner.stdout.close()
    assert not dead[0].exists() and not dead[1].exists()
    assert all(p.exists() for p in (*live, *young, *others))
    # The owner is gone now: its segment is dead as well; the young one still is not touched.
    assert clean_dead_segments(tmp_path) == Cleaned(1, 100)
    assert young[0].exists()
    os.utime(young[1], (time.time() - 2.0,) * 2)          # a second later: unlocked, so dead
    assert clean_dead_segments(tmp_path) == Cleaned(1, 50)


def test_missing_folder_is_nothing_to_clean(tmp_path):
    assert dead_segments(tmp_path / "none") == []
    assert clean_dead_segments(tmp_path / "none") == Cleaned(0, 0)


def test_cli_dry_run_lists_and_keeps(tmp_path):
    dead = _segment(tmp_path, "fastrtps_fedcba9876543210", 10, 60)
    script = str(ROOT / "scripts" / "shm_clean.py")
    out = subprocess.run([sys.executable, script, "--dir", str(tmp_path), "--dry-run"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.split() == [str(dead[0])]
    assert dead[0].exists()
    out = subprocess.run([sys.executable, script, "--dir", str(tmp_path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and "removed 1 segments" in out.stderr
    assert not dead[0].exists() and not dead[1].exists()
