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
Independent in-process runs on Dask distributed, with a result cache (ROS-free).

Every study is many independent in-process runs. `map_runs` runs a picklable function on every
item of a list and returns the results in item order (`Engine.map` does the same and keeps one
cluster across several batches, as the tuning needs):

* serially in this process, with ``jobs=1`` and no scheduler;
* on a `distributed.LocalCluster` (default) of ``jobs`` single-threaded worker processes
  (default: the cores this process may use); its scheduler, workers and dashboard listen on
  127.0.0.1 only, on ports the system picks;
* on a running cluster, ``scheduler="tcp://HOST:8786"`` (``dask scheduler`` and ``dask worker``
  processes; the workers need the same project checkout and venv).

A run is seeded from its own scenario (``Scenario.seed``), never from the worker, so the results
are the same bit for bit whichever engine runs them (on workers of the same CPU model: numba
compiles for the CPU it runs on).

The result cache (``cache``, a folder) holds one file per run, named after the SHA-256 of the
canonical JSON (sorted keys, exact floats) of the run function's name, the code version
(`code_version`) and the run's key: the item itself, or what ``key(item)`` returns (the
studies pass the resolved scenario data, ``Scenario.data``, and what else the run depends on).
A study that stops half-way resumes from its cache; a changed scenario or changed code misses.
The files are pickles: a cache folder is trusted like the code.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import os
import pickle
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from iasbrr_common.console import Tally
from iasbrr_bringup.scenario import ScenarioError

__all__ = ["EngineConfig", "Engine", "map_runs", "code_version", "run_key", "default_jobs",
           "add_engine_arguments", "engine_config", "LOOPBACK", "CODE_PACKAGES",
           "WORKER_CONFIG"]

LOOPBACK = "127.0.0.1"
# the packages whose sources make the code version (every package an in-process run imports)
CODE_PACKAGES = ("iasbrr_common", "iasbrr_sim", "formation_leader", "obstacle_field",
                 "iasbrr_control", "iasbrr_recording", "iasbrr_bringup", "iasbrr_studies")
_VERSIONED = ("numpy", "numba", "llvmlite", "scipy")
# Dask settings of the local workers: the run thread holds the GIL for a whole run, and the
# worker's sampling profiler (every 10 ms) and event-loop tick (every 20 ms) take it back many
# times a second; on a busy machine each hand-over waits for a free core. Without them a
# worker's runs cost the CPU time of the same runs in one process. (Environment variables
# DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False, DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s
# do the same for ``dask worker``.)
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s"}


def default_jobs() -> int:
    """Return the number of cores this process may run on (the default worker count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


_CODE_VERSION: str | None = None


def code_version() -> str:
    """
    Return a hash of the sources of `CODE_PACKAGES` and the numeric libraries' versions.

    Any edit of a package's Python sources, or another numpy, numba, llvmlite, scipy or Python,
    gives another version (and so other cache entries).
    """
    global _CODE_VERSION
    if _CODE_VERSION is None:
        digest = hashlib.sha256(sys.version.encode())
        for name in _VERSIONED:
            digest.update(f"{name}=={importlib.metadata.version(name)}".encode())
        for pkg in CODE_PACKAGES:
            folder = Path(importlib.util.find_spec(pkg).submodule_search_locations[0])
            for path in sorted(folder.glob("*.py")):
                digest.update(f"{pkg}/{path.name}".encode())
                digest.update(path.read_bytes())
        _CODE_VERSION = digest.hexdigest()[:16]
    return _CODE_VERSION


def _name(fn: Callable) -> str:
    inner = getattr(fn, "func", fn)                 # a functools.partial names its function
    return f"{inner.__module__}.{inner.__qualname__}"


def run_key(fn: Callable, key: Any) -> str:
    """
    Return the cache name of a run: SHA-256 of the canonical JSON of fn, code, key.

    ``fn``'s name (a `functools.partial` also gives its arguments), `code_version` and ``key``
    (JSON data).
    """
    doc = {"run": _name(fn), "code": code_version(), "key": key}
    if hasattr(fn, "func"):
        doc["args"] = [list(fn.args), fn.keywords]
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class EngineConfig:
    """
    Where the runs of a study go.

    ``jobs``: local worker processes (None: `default_jobs`; 1 without a scheduler: serially in
    this process); ``scheduler``: the address of a running Dask scheduler (then ``jobs`` is not
    used); ``cache``: the result cache folder (None: no cache); ``progress``: the count of runs
    on stderr.
    """

    jobs: int | None = None
    scheduler: str | None = None
    cache: Path | None = None
    progress: bool = True


class Engine:
    """
    A map of picklable run functions over independent items (module docstring).

    Use as a context manager; the cluster starts at the first batch that has runs to compute
    and stays until `close`. `map` may be called from several threads at once.
    """

    def __init__(self, config: EngineConfig | None = None) -> None:
        self.config = config or EngineConfig(jobs=1, progress=False)
        jobs = self.config.jobs
        if jobs is not None and jobs < 1:
            raise ValueError(f"--jobs: must be at least 1, got {jobs}")
        self.jobs = jobs or default_jobs()
        self.tally = Tally("runs", enabled=self.config.progress)
        self._client = self._cluster = None
        self._closed = False
        self._lock = threading.Lock()

    @property
    def serial(self) -> bool:
        """True when the runs go one after another in this process."""
        return self.config.scheduler is None and self.jobs == 1

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def say(self, msg: str) -> None:
        """Print a progress message on stderr (above the count of runs)."""
        self.tally.say(msg)

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], *,
            key: Callable[[Any], Any] | None = None,
            describe: Callable[[Any, Any], str | None] | None = None) -> list:
        """
        Return ``[fn(item) for item in items]``, the runs spread over the engine's workers.

        ``fn`` and the items must pickle (``fn`` a module-level function or a
        `functools.partial` of one). ``key(item)``: the JSON data the run depends on besides
        ``fn`` and the code (default: the item itself), for the cache. ``describe(item,
        result)``: a progress line per run as it ends (None: none).
        """
        items = list(items)
        out: list = [None] * len(items)
        names = self._cache_names(fn, items, key)
        self.tally.add(len(items))
        todo = []
        for i, item in enumerate(items):
            hit, value = self._load(names[i])
            if hit:
                out[i] = value
                self._done(i, items, value, describe, cached=True)
            else:
                todo.append(i)
        if self.serial:
            for i in todo:
                if self._closed:
                    raise RuntimeError("the engine is closed")
                out[i] = fn(items[i])
                self._store(names[i], out[i])
                self._done(i, items, out[i], describe)
            return out
        if not todo:                                # all from the cache: no cluster needed
            return out
        from distributed import as_completed
        client = self._connect()
        futures = {client.submit(fn, items[i], pure=False): i for i in todo}
        try:
            for future in as_completed(futures):
                i = futures[future]
                out[i] = future.result()
                self._store(names[i], out[i])
                self._done(i, items, out[i], describe)
        finally:
            with self._lock:
                if not self._closed:
                    client.cancel([f for f in futures if not f.done()])
        return out

    def close(self) -> None:
        """
        Stop the local cluster (if this engine started one) and end the progress line.

        Runs still in flight are cancelled (their `map` raises), and no `map` runs any more.
        """
        self.tally.close()
        with self._lock:
            self._closed = True
            if self._client is not None:
                self._client.close()
            if self._cluster is not None:
                self._cluster.close()
            self._client = self._cluster = None

    # ------------------------------------------------------------------------ internals

    def _done(self, i, items, result, describe, cached=False) -> None:
        self.tally.tick(cached)
        line = describe(items[i], result) if describe is not None else None
        if line:
            self.say(("(cached) " if cached else "") + line)

    def _cache_names(self, fn, items, key) -> list[str | None]:
        if self.config.cache is None:
            return [None] * len(items)
        return [run_key(fn, item if key is None else key(item)) for item in items]

    def _path(self, name: str) -> Path:
        return Path(self.config.cache) / name[:2] / f"{name}.pkl"

    def _load(self, name: str | None) -> tuple[bool, Any]:
        if name is None:
            return False, None
        try:
            with open(self._path(name), "rb") as fh:
                return True, pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError):
            return False, None

    def _store(self, name: str | None, value: Any) -> None:
        if name is None:
            return
        path = self._path(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:             # whole files only: write, then rename
            pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)

    def _connect(self):
        with self._lock:
            if self._closed:
                raise RuntimeError("the engine is closed")
            if self._client is not None:
                return self._client
            import logging

            import dask
            from distributed import Client, LocalCluster
            if self.config.scheduler is not None:
                self._client = Client(self.config.scheduler, timeout="60s")
                where = f"scheduler {self.config.scheduler}"
            else:
                with dask.config.set(WORKER_CONFIG):      # the workers start in here
                    self._cluster = LocalCluster(
                        n_workers=self.jobs, threads_per_worker=1, processes=True,
                        host=LOOPBACK, scheduler_port=0, dashboard_address=f"{LOOPBACK}:0",
                        worker_dashboard_address=None, silence_logs=logging.CRITICAL)
                self._client = Client(self._cluster)
                where = f"local cluster of {self.jobs} worker processes"
            # a local scheduler serves the dashboard only with bokeh installed
            link = self._client.dashboard_link if (
                self.config.scheduler is not None or importlib.util.find_spec("bokeh")) else None
            self.tally.say(f"runs on the {where}" + (f"; dashboard: {link}" if link else ""))
            return self._client


def map_runs(fn: Callable[[Any], Any], items: Sequence[Any], *,
             config: EngineConfig | None = None, key: Callable[[Any], Any] | None = None,
             describe: Callable[[Any, Any], str | None] | None = None) -> list:
    """
    Return ``[fn(item) for item in items]`` computed on the engine ``config`` names.

    One batch on its own `Engine` (started and stopped here); see `Engine.map` for ``key`` and
    ``describe``. None: serially in this process, no cache, no progress.
    """
    with Engine(config) as engine:
        return engine.map(fn, items, key=key, describe=describe)


def add_engine_arguments(parser, cache_default: str = "OUT/cache") -> None:
    """Add ``--jobs``, ``--scheduler``, ``--cache`` and ``--no-cache`` to ``parser``."""
    parser.add_argument("--jobs", type=int, default=None,
                        help="local worker processes (default: the cores; 1: serially in this "
                             "process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a running Dask cluster, e.g. tcp://HOST:8786 (--jobs is "
                             "then not used)")
    parser.add_argument("--cache", metavar="DIR", type=Path,
                        help=f"result cache folder (default: {cache_default}); a run already "
                             "in it with the same scenario and code is not run again")
    parser.add_argument("--no-cache", action="store_true", help="no result cache")


def engine_config(args, out: Path | None, progress: bool = True) -> EngineConfig:
    """
    Return the `EngineConfig` of parsed `add_engine_arguments` options.

    ``out``: the study's output folder, whose ``cache`` subfolder is the default cache (None:
    no default cache).
    """
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError(f"--jobs: must be at least 1, got {args.jobs}")
    cache = None if args.no_cache else (
        args.cache if args.cache is not None else (Path(out) / "cache" if out else None))
    return EngineConfig(jobs=args.jobs, scheduler=args.scheduler, cache=cache,
                        progress=progress)
