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
Where a study's independent runs execute: one function maps a run over its cases (ROS-free).

`map_runs` is the one door of the held-out validation to its compute: serially in this process
(``jobs=1``) or in ``jobs`` worker processes; the results come back in case order and are the
same bit for bit either way (every run is deterministic and depends on its case alone).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Sequence

from iasbrr_bringup.scenario import ScenarioError

__all__ = ["map_runs"]


def map_runs(fn: Callable[[Any], Any], items: Sequence[Any], *, jobs: int = 1,
             scheduler: str | None = None,
             progress: Callable[[int, int, Any], None] | None = None) -> list:
    """
    Return ``[fn(item) for item in items]``, in that order, on ``jobs`` processes.

    ``fn`` and the items must pickle (a module-level function, plain data) when ``jobs > 1``.
    ``progress(done, total, result)`` is called as each result arrives, in order.
    ``scheduler`` (the address of a cluster's scheduler) is not available yet: a
    `ScenarioError`.
    """
    if scheduler is not None:
        raise ScenarioError(f"--scheduler: running on a cluster ({scheduler}) is not available "
                            "yet; use --jobs")
    if jobs < 1:
        raise ScenarioError(f"--jobs: must be at least 1, got {jobs}")
    items = list(items)
    out: list = []

    def collect(results) -> list:
        for result in results:
            out.append(result)
            if progress is not None:
                progress(len(out), len(items), result)
        return out

    if jobs == 1 or len(items) < 2:
        return collect(fn(item) for item in items)
    with ProcessPoolExecutor(max_workers=min(jobs, len(items))) as pool:
        return collect(pool.map(fn, items))
