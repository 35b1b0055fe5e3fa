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
Shared-memory segments of dead Fast DDS processes (what `fastdds shm clean` does).

Fast DDS's shared-memory transport maps a segment ``/dev/shm/fastrtps_<16 hex>`` per
participant, next to a lock file ``<segment>_el`` that the owner holds (``flock``) while it
lives. A participant that ends normally removes both; one killed by SIGKILL (a crash, or the
crash tests) leaves them behind, a few MB each, and nothing removes them: the wheels ship no
``fastdds`` command. A lock file nobody holds marks a dead owner. Lock files younger than
``min_age_s`` are left alone, so a process that has created its lock file but not yet locked
it is never touched.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SHM_DIR", "Cleaned", "clean_dead_segments", "dead_segments", "segment_of"]

SHM_DIR = Path("/dev/shm")
_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_el$")


@dataclass(frozen=True)
class Cleaned:
    segments: int
    bytes: int


def segment_of(lock: Path) -> Path:
    """Return the segment a lock file ``<segment>_el`` belongs to."""
    return lock.with_name(lock.name.removesuffix("_el"))


def _held(lock: Path) -> bool:
    """Whether a live process holds ``lock`` (an exclusive flock of our own fails)."""
    try:
        with open(lock, "ab") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    return False


def dead_segments(shm_dir: Path = SHM_DIR, min_age_s: float = 1.0) -> list[Path]:
    """Lock files of segments whose owner is gone (oldest first)."""
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return []
    now = time.time()
    found = []
    for name in names:
        if not _LOCK.match(name):
            continue
        lock = Path(shm_dir) / name
        try:
            mtime = lock.stat().st_mtime
        except FileNotFoundError:
            continue
        if now - mtime >= min_age_s and not _held(lock):
            found.append((mtime, lock))
    return [lock for _, lock in sorted(found)]


def clean_dead_segments(shm_dir: Path = SHM_DIR, min_age_s: float = 1.0) -> Cleaned:
    """Remove every segment (and its lock file) whose owner is gone."""
    segments = size = 0
    for lock in dead_segments(shm_dir, min_age_s):
        for path in (segment_of(lock), lock):
            try:
                size += path.stat().st_size
                path.unlink()
            except FileNotFoundError:
                pass
        segments += 1
    return Cleaned(segments, size)
