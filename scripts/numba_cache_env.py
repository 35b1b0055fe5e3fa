"""
Keep numba's on-disk cache of the core kernels consistent with the sources.

numba's ``cache=True`` invalidates a cached kernel only when the kernel's own file changes, not
when a kernel it calls (in another module) changes, so after editing, say, the potential field a
development checkout could silently run a stale reference-run kernel. The development install
(`scripts/setup.sh`) therefore runs this file at every interpreter start (a ``.pth`` line, with
``runpy`` so that no project package is imported early), which points
``NUMBA_CACHE_DIR`` at a folder named after a hash of all core sources: any edit selects a fresh
cache. Installed (colcon) copies keep numba's default, next to the installed files.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def configure() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    src = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
    digest = hashlib.sha1()
    for path in sorted(src.glob("*/*/*.py")):
        if path.name.endswith("_node.py") or path.name.startswith("ros_") \
                or path.name == "launcher.py":
            continue                    # ROS adapters hold no kernels
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    os.environ["NUMBA_CACHE_DIR"] = str(src.parents[1] / ".numba_cache" / digest.hexdigest()[:16])


configure()
