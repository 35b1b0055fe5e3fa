"""Property-based tests of the scenario loader (`iasbrr_bringup.scenario`).

Every strategy starts from the shipped, valid ``p2p.yaml`` and damages it: a leaf replaced by a
value of the wrong kind, an unknown key inserted, a key deleted, the YAML text mangled, the
communication graph rewired, numbers pushed out of range.  Whatever happens, the loader either
accepts the document or raises exactly one `ScenarioError` whose one-line message starts with
the dotted key at fault -- never another exception.  Every accepted document is run for
`RUN_PERIODS` control periods in-process: its state, commands and metrics must be finite, with
no numpy warning.  Runs of ``scripts/simulate.py`` check the command-line contract.

The examples are fixed (the "suite" profile of tests/conftest.py: derandomised, no shrinking);
``scripts/fuzz.py`` draws new ones and saves any failure to tests/regressions/.
"""

import ast
import copy
import dataclasses
import math
import os
import re
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

import yaml
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import ScenarioError, load_scenario, parse_scenario, scenario_dir

from _infra import PACKAGES, ROOT, SRC, examples

SIMULATE = ROOT / "scripts" / "simulate.py"
P2P_TEXT = (scenario_dir() / "p2p.yaml").read_text()
P2P = yaml.safe_load(P2P_TEXT)
NAMES = tuple(r["name"] for r in P2P["robots"])

RUN_PERIODS = 3             # control periods every accepted document is run for


def _runs_finite(sc) -> None:
    """A few periods of an accepted scenario: finite state, commands and metrics, no warning."""
    short = dataclasses.replace(sc, duration=min(sc.duration, RUN_PERIODS * sc.dt))
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # a numpy overflow warning fails the example
        result = simulate(short)
        report = summary(result)
    assert result.diverged is None, result.diverged
    assert np.isfinite(result.state).all() and np.isfinite(result.u).all()
    values = [*report["metrics"].values(), *report["tilt_metrics"].values(),
              report["final_formation_error_m"], report["max_abs_tilt_rad"]]
    assert all(math.isfinite(v) for v in values), report["metrics"]


_runs_finite(parse_scenario(P2P))   # the first run loads the kernels: not in a timed example


def fast(n: int) -> settings:
    """``n`` examples (more when fuzzing); everything else from the loaded profile."""
    return settings(max_examples=examples(n))


def _p2p() -> dict:
    return copy.deepcopy(P2P)


# --------------------------------------------------------------------------- tree helpers

def _paths(node, prefix=()):
    """Every path (tuple of keys / list indices) below ``node``, containers included."""
    items = (node.items() if isinstance(node, dict)
             else enumerate(node) if isinstance(node, list) else ())
    for key, child in items:
        yield prefix + (key,)
        yield from _paths(child, prefix + (key,))


def _mapping_paths(node):
    """Paths of every mapping in ``node`` (the root is ``()``)."""
    root = [()] if isinstance(node, dict) else []
    return root + [p for p in _paths(node) if isinstance(_get(node, p), dict)]


def _get(data, path):
    for key in path:
        data = data[key]
    return data


def _dotted(path) -> str:
    out = ""
    for key in path:
        out += f"[{key}]" if isinstance(key, int) else (f".{key}" if out else str(key))
    return out


ALL_PATHS = list(_paths(P2P))
LEAF_PATHS = [p for p in ALL_PATHS if not isinstance(_get(P2P, p), (dict, list))]
KEY_PATHS = [p for p in ALL_PATHS if isinstance(p[-1], str)]
MAPPINGS = _mapping_paths(P2P)

# a key segment: a plain name, or (for odd unknown keys) a quoted repr; then list indices
_SEGMENT = r"""(?:[\w-]+|'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")(?:\[\d+\])*"""
_KEY_RE = re.compile(rf"^({_SEGMENT}(?:\.{_SEGMENT})*):")
_TOKEN_RE = re.compile(r"""([\w-]+)|('(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")|\[(\d+)\]""")


def _leading_key(message: str) -> str:
    match = _KEY_RE.match(message)
    assert match, f"message does not start with a dotted key: {message!r}"
    return match.group(1)


def _parse_dotted(key: str):
    return tuple(int(i) if i else ast.literal_eval(quoted) if quoted else name
                 for name, quoted, i in _TOKEN_RE.findall(key))


def _exists(data, path) -> bool:
    try:
        _get(data, path)
    except (KeyError, IndexError, TypeError):
        return False
    return True


def _assert_names_document_key(message: str, data) -> str:
    """One line, starting with a dotted key that exists in ``data`` (or whose parent does)."""
    assert "\n" not in message and "\r" not in message, repr(message)
    key = _leading_key(message)
    path = _parse_dotted(key)
    if path == ("scenario",):
        return key
    assert _exists(data, path) or _exists(data, path[:-1]), \
        f"{key!r} is not a key of the document: {message!r}"
    return key


def _parse(data):
    """parse_scenario -> the message on ScenarioError (anything else fails), or None on success,
    after a short run of the accepted scenario (`_runs_finite`)."""
    try:
        sc = parse_scenario(data)
    except ScenarioError as exc:
        return str(exc)
    _runs_finite(sc)
    return None


# --------------------------------------------------------------------------- value strategies

HUGE_INT = 10 ** 400                                  # no float can hold it
wrong_values = st.one_of(
    st.text(max_size=12),
    st.none(),
    st.booleans(),
    st.lists(st.one_of(st.integers(-5, 5), st.text(max_size=3)), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(-5, 5), max_size=2),
    st.sampled_from([math.nan, math.inf, -math.inf, 0, 0.0, -0.0, -1, -1.0, 1e308, -1e308,
                     1e-308, 5e-324, HUGE_INT, -HUGE_INT, 2 ** 63, -(2 ** 63), 10 ** 30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10 ** 30, max_value=10 ** 30),
    st.integers(min_value=2 ** 62, max_value=2 ** 65),              # around int64's end
    st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
                 lambda inner: st.lists(inner, max_size=3)
                 | st.dictionaries(st.text(max_size=3), inner, max_size=3),
                 max_leaves=8),                                     # nested junk
)

# Keys that the loader knows somewhere (inserting one of these may legitimately be accepted).
KNOWN_KEYS = {"tilt", "velocity", "tilt_rate", "offsets", "list", "field", "obstacles",
              "disturbances", "learning_rates", "v_max", "a_max", "speed", "radius", "center",
              "phase", "omega", "position"}
unknown_keys = st.one_of(
    st.text(min_size=1, max_size=12),
    st.from_regex(r"\A[a-z_][a-z0-9_]{0,10}\Z"),
    st.integers(-100, 100),
    st.booleans(),
    st.floats(allow_nan=False),
).filter(lambda k: k not in KNOWN_KEYS)


# --------------------------------------------------------------------------- 1. wrong kinds

# Other shipped scenarios reach the sections p2p leaves out (obstacles, field, circle motion).
OTHERS = {name: yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())
          for name in ("p2p_obstacles", "circle_obstacles")}
base_and_path = st.one_of(
    st.tuples(st.just(P2P), st.sampled_from(ALL_PATHS)),
    *(st.tuples(st.just(doc), st.sampled_from(list(_paths(doc)))) for doc in OTHERS.values()))
base_and_mapping = st.one_of(
    st.tuples(st.just(P2P), st.sampled_from(MAPPINGS)),
    *(st.tuples(st.just(doc), st.sampled_from(_mapping_paths(doc))) for doc in OTHERS.values()))


@fast(600)
@given(base=base_and_path, value=wrong_values)
def test_any_node_replaced_by_a_wrong_value_is_one_named_error(base, value):
    doc, path = base
    data = copy.deepcopy(doc)
    parent = _get(data, path[:-1])
    parent[path[-1]] = value
    message = _parse(data)
    if message is not None:
        _assert_names_document_key(message, data)


NUMERIC_PATHS = [p for p in LEAF_PATHS if isinstance(_get(P2P, p), (int, float))
                 and not isinstance(_get(P2P, p), bool)]


@fast(300)
@given(path=st.sampled_from(NUMERIC_PATHS),
       value=st.sampled_from([math.nan, math.inf, -math.inf, HUGE_INT, -HUGE_INT, "1.0", None,
                              [], {}, True]))
def test_non_finite_or_non_numeric_numbers_name_their_key(path, value):
    """A numeric leaf replaced by NaN/±inf/a too-big int/a non-number: error at that key."""
    data = _p2p()
    _get(data, path[:-1])[path[-1]] = value
    message = _parse(data)
    if path[:1] == ("graph",):              # edge weights live inside the graph section
        assert message is not None and message.startswith("graph")
        return
    assert message is not None, f"{_dotted(path)} = {value!r} was accepted"
    key = _assert_names_document_key(message, data)
    assert _dotted(path).startswith(key), (path, message)


# --------------------------------------------------------------------------- 2. unknown keys

@fast(300)
@given(base=base_and_mapping, key=unknown_keys, value=wrong_values)
def test_unknown_key_is_refused_naming_it(base, key, value):
    doc, where = base
    data = copy.deepcopy(doc)
    mapping = _get(data, where)
    assume(key not in mapping)
    mapping[key] = value
    message = _parse(data)
    assert message is not None, f"unknown key {key!r} at {_dotted(where) or 'top level'} passed"
    assert "\n" not in message and "\r" not in message, repr(message)
    assert "unknown key" in message, message
    prefix = f"{_dotted(where)}." if where else ""
    head = message.split(": unknown key")[0]
    assert head.startswith(prefix), message
    named = head[len(prefix):]
    assert named in (str(key), repr(key)), (key, message)


# --------------------------------------------------------------------------- 3. deleted keys

@fast(200)
@given(path=st.sampled_from(KEY_PATHS))
def test_deleted_key_has_a_default_or_is_missing(path):
    data = _p2p()
    del _get(data, path[:-1])[path[-1]]
    message = _parse(data)
    if message is None:                     # a default: `_parse` ran the document
        return
    dotted = _dotted(path)
    if path == ("graph", "edges"):          # default [] leaves robot_2/3 without the leader
        assert message.startswith("graph:") and "robot_2" in message, message
        return
    assert "\n" not in message, repr(message)
    key = _leading_key(message)
    # the deleted key itself, or a required key inside the deleted (defaulted) section
    assert key == dotted or key.startswith(dotted + ".") or key.startswith(dotted + "["), \
        (dotted, message)
    assert message.startswith(f"{key}: missing"), message


# --------------------------------------------------------------------------- 4. malformed YAML

def _load_text(payload):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.yaml"
        if isinstance(payload, bytes):
            path.write_bytes(payload)
        else:
            path.write_text(payload, encoding="utf-8")
        try:
            sc = load_scenario(path)
        except ScenarioError as exc:
            return str(exc)
    _runs_finite(sc)
    return None


# 2 kB of nested aliases standing for 10^9 values (hung the loader in an error's repr)
ALIAS_BOMB = "".join([f"x_{i}: &a{i} [" + ", ".join([f"*a{i - 1}" if i else "1"] * 10) + "]\n"
                      for i in range(9)])
utf8_chars = st.characters(blacklist_categories=("Cs",))     # no lone surrogates
yaml_noise = st.sampled_from(list(":-[]{}&*!|>'\"%@`#,?\t\n ")) | utf8_chars
payloads = st.one_of(
    st.binary(max_size=200),
    st.text(alphabet=utf8_chars, max_size=200),
    st.text(alphabet=yaml_noise, max_size=120),
    st.integers(0, len(P2P_TEXT)).map(lambda k: P2P_TEXT[:k]),
    st.tuples(st.integers(0, len(P2P_TEXT)), st.text(alphabet=yaml_noise, max_size=20))
    .map(lambda t: P2P_TEXT[:t[0]] + t[1] + P2P_TEXT[t[0]:]),
    st.tuples(st.integers(0, len(P2P_TEXT)), st.binary(min_size=1, max_size=4))
    .map(lambda t: P2P_TEXT.encode()[:t[0]] + t[1] + P2P_TEXT.encode()[t[0]:]),
    # scalars that the YAML constructor itself refuses with ValueError, and deep nesting
    st.sampled_from(["seed: 2001-13-45", "seed: 2001-02-30 10:00:00", "seed: !!float abc",
                     "seed: 1" + "0" * 5000, "seed: " + "[" * 5000 + "]" * 5000,
                     "robots: &r [*r]", "a: &x {b: *x}", "seed: *a8"])
    .map(lambda line: ALIAS_BOMB + P2P_TEXT.replace("seed: 0", line) if line == "seed: *a8"
         else P2P_TEXT.replace("seed: 0", line) if line.startswith("seed")
         else P2P_TEXT + line + "\n"),
)


@fast(300)
@given(payload=payloads)
@example(payload=ALIAS_BOMB + P2P_TEXT.replace("seed: 0", "seed: *a8"))
def test_malformed_yaml_is_one_line_error(payload):
    message = _load_text(payload)
    if message is not None:
        assert "\n" not in message and "\r" not in message, repr(message)
        _leading_key(message)


# --------------------------------------------------------------------------- 5. graphs

def _unreachable(edges, pinned):
    reached = set(pinned)
    changed = True
    while changed:
        changed = False
        for source, target in edges:
            if source in reached and target not in reached:
                reached.add(target)
                changed = True
    return [n for n in NAMES if n not in reached]


robot = st.sampled_from(NAMES)
edge_lists = st.lists(st.tuples(robot, robot).filter(lambda e: e[0] != e[1]),
                      unique=True, max_size=6)
pin_sets = st.lists(robot, unique=True, max_size=3)


def _with_graph(edges, pinned):
    data = _p2p()
    data["graph"] = {"edges": [list(e) for e in edges], "pinned": pinned}
    return data


@fast(200)
@given(edges=edge_lists, pinned=pin_sets | st.dictionaries(robot, st.floats(0.5, 2.0)))
def test_graph_with_unreachable_robots_is_refused_naming_them(edges, pinned):
    missing = _unreachable(edges, list(pinned))
    message = _parse(_with_graph(edges, pinned))
    if missing:
        assert message is not None, (edges, pinned)
        assert message.startswith("graph:") and "without a directed path" in message, message
        for name in missing:
            assert name in message, (missing, message)
        for name in set(NAMES) - set(missing):
            assert name not in message.split("leader:", 1)[-1], (missing, message)
    elif message is not None:                  # reachable: only Gamma/conditioning may refuse
        _assert_names_document_key(message, _with_graph(edges, pinned))
        assert message.startswith(("graph:", "controller.gains.k3:")), message


@st.composite
def spanning_trees(draw):
    """A forest over the robots whose roots are pinned: every robot hears the leader once."""
    order = draw(st.permutations(NAMES))
    edges, pinned = [], [order[0]]
    for k in range(1, len(order)):
        parent = draw(st.sampled_from([None, *order[:k]]))
        if parent is None:
            pinned.append(order[k])
        else:
            edges.append((parent, order[k]))
    return edges, pinned


weights = st.one_of(st.floats(0.1, 10.0), st.sampled_from(
    [HUGE_INT, -HUGE_INT, 2 ** 63, math.nan, math.inf, -1.0, 0, "1", None, [], True]))


@fast(200)
@given(edges=edge_lists, pinned=pin_sets.filter(bool), edge_w=st.lists(weights, max_size=6),
       pin_w=st.lists(weights, max_size=3))
def test_any_edge_or_pin_weight_is_accepted_or_one_named_error(edges, pinned, edge_w, pin_w):
    edges = [(*e, w) for e, w in zip(edges, edge_w)] + list(edges[len(edge_w):])
    pins = dict(zip(pinned, pin_w + [1.0] * len(pinned)))
    message = _parse(_with_graph(edges, pins))
    if message is not None:
        _assert_names_document_key(message, _with_graph(edges, pins))


@fast(100)
@given(tree=spanning_trees())
def test_spanning_trees_parse(tree):
    edges, pinned = tree
    sc = parse_scenario(_with_graph(edges, pinned))
    _runs_finite(sc)
    assert sc.graph.names == NAMES
    assert sc.graph.reachable_from_leader().all()


@fast(50)
@given(edges=edge_lists, pinned=pin_sets, loop=robot)
def test_self_loops_are_refused(edges, pinned, loop):
    message = _parse(_with_graph([*edges, (loop, loop)], pinned or [NAMES[0]]))
    assert message is not None and message.startswith("graph:"), message
    assert "self-loop" in message and loop in message, message


@fast(50)
@given(i=st.integers(0, len(NAMES) - 1), j=st.integers(0, len(NAMES) - 1))
def test_duplicate_robot_names_are_refused(i, j):
    assume(i != j)
    data = _p2p()
    data["robots"][j]["name"] = data["robots"][i]["name"]
    message = _parse(data)
    assert message is not None
    later = max(i, j)
    assert message.startswith(f"robots[{later}].name: duplicate robot name"), message


# --------------------------------------------------------------------------- 6. numbers

VARIATIONS = ("body_mass", "ball_mass", "com_height", "body_inertia")
GAINS = ("k1", "k2", "k3", "k4", "k5", "sgn_width")
non_positive = st.one_of(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False),
                         st.integers(max_value=0))
non_integer = st.one_of(st.floats(allow_nan=False, allow_infinity=False)
                        .filter(lambda v: v != int(v)), st.text(max_size=4), st.booleans(),
                        st.none())

bad_numbers = st.one_of(
    st.tuples(st.sampled_from([("plant", "uncertainty", v) for v in VARIATIONS]),
              st.floats(max_value=-1.0, allow_nan=False, allow_infinity=False)
              | st.integers(max_value=-1)),
    st.tuples(st.sampled_from([("controller", "gains", g) for g in GAINS]), non_positive),
    st.tuples(st.just(("control_rate",)), non_positive),
    st.tuples(st.just(("duration",)), non_positive),
    st.tuples(st.just(("fall_limit",)), non_positive),
    st.tuples(st.just(("formation", "side")), non_positive),
    st.tuples(st.just(("plant", "uncertainty", "friction", "coulomb_eps")), non_positive),
    st.tuples(st.sampled_from([("plant", "uncertainty", "friction", k)
                               for k in ("b_m", "b_k", "b_b", "c_m", "c_k")]),
              st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False)
              | st.integers(max_value=-1)),
    st.tuples(st.sampled_from([("plant", "sensor_noise", k) for k in ("x", "theta", "v",
                                                                      "omega")]),
              st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False)),
    st.tuples(st.just(("trajectory", "T")), non_positive),
    st.tuples(st.sampled_from([("duration",), ("control_rate",)]),   # would log too much
              st.floats(1e9, 1e308) | st.integers(10 ** 9, 10 ** 308)),
    st.tuples(st.just(("plant_substeps",)), non_integer | non_positive),
    st.tuples(st.just(("seed",)), non_integer | st.integers(max_value=-1)),
    st.tuples(st.sampled_from([("controller", "orfbls", k)
                               for k in ("n_inputs", "n_subsystems", "n_rules",
                                         "n_enhancement")]),
              non_positive),
)


@fast(300)
@given(case=bad_numbers)
def test_out_of_range_numbers_name_their_key(case):
    path, value = case
    data = _p2p()
    _get(data, path[:-1])[path[-1]] = value
    message = _parse(data)
    assert message is not None, f"{_dotted(path)} = {value!r} was accepted"
    assert "\n" not in message, repr(message)
    expected = _dotted(path)
    assert message.startswith(expected + ":"), (path, value, message)


fall_limits = st.floats(0.05, 1.5)
tilt_pairs = st.tuples(st.integers(0, len(NAMES) - 1), st.integers(0, 1),
                       st.floats(allow_nan=False, allow_infinity=False)
                       | st.integers(-10**6, 10**6))


@fast(200)
@given(fall_limit=fall_limits, case=tilt_pairs)
def test_initial_tilt_is_judged_by_fall_limit(fall_limit, case):
    """An initial |tilt| at or past fall_limit is refused naming robots[i].initial.tilt[p];
    one below it is accepted."""
    robot, plane, tilt = case
    data = _p2p()
    data["fall_limit"] = fall_limit
    initial = data["robots"][robot].setdefault("initial", {})
    initial["tilt"] = [0.0, 0.0]
    initial["tilt"][plane] = tilt
    message = _parse(data)
    if abs(tilt) < fall_limit:
        assert message is None, message
    else:
        assert message is not None and message.startswith(
            f"robots[{robot}].initial.tilt[{plane}]: "), message


# --------------------------------------------------------------------------- 7. command line

def _env():
    env = dict(os.environ)
    paths = [str(SRC / p) for p in PACKAGES]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


@st.composite
def bad_files(draw):
    """(kind, bytes) of a scenario file that the loader refuses before any simulation."""
    kind = draw(st.sampled_from(["wrong_value", "unknown_key", "bad_yaml"]))
    data = _p2p()
    if kind == "wrong_value":
        path = draw(st.sampled_from(LEAF_PATHS))
        _get(data, path[:-1])[path[-1]] = draw(st.sampled_from(
            [None, "text", [1, 2], {"a": 1}, -1, 0, True, 1e308]))
        body = yaml.safe_dump(data).encode()
    elif kind == "unknown_key":
        where = draw(st.sampled_from(MAPPINGS))
        _get(data, where)[draw(st.from_regex(r"\Azz_[a-z]{1,6}\Z"))] = 1
        body = yaml.safe_dump(data).encode()
    else:
        k = draw(st.integers(1, len(P2P_TEXT) - 1))
        body = P2P_TEXT.encode()[:k] + draw(st.sampled_from([b"\n  - [: {", b"\xff\xfe", b"\t:"]))
    return kind, body


@settings(max_examples=3, deadline=120_000,        # three subprocesses, whatever the profile
          suppress_health_check=list(HealthCheck))
@given(bad=bad_files())
def test_cli_refuses_bad_files_with_one_error_line(bad):
    kind, body = bad
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{kind}.yaml"
        path.write_bytes(body)
        try:                                   # only files refused before simulating
            load_scenario(path)
        except ScenarioError:
            pass
        else:
            assume(False)
        proc = subprocess.run([sys.executable, str(SIMULATE), str(path), "--json"],
                              capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert proc.stdout == ""


# --------------------------------------------------------------------------- 8. magnitudes

BEYOND = [   # (path, value, key the message names): past LIMITS distance / speed / magnitude
    (("formation", "side"), 1e308, "formation.side"),
    (("formation", "side"), 2e4, "formation.side"),
    (("robots", 1, "initial", "position"), [1e308, 0.0], "robots[1].initial.position"),
    (("robots", 0, "initial", "velocity"), [0.0, 101.0], "robots[0].initial.velocity"),
    (("robots", 2, "initial", "tilt_rate"), [1e5, 0.0], "robots[2].initial.tilt_rate"),
    (("trajectory", "goal"), [1e4, 1.0], "trajectory.goal"),
    (("trajectory", "T"), 1e-6, "trajectory.T"),
    (("trajectory", "T"), 1e-308, "trajectory.T"),
    (("trajectory", "t0"), -1e308, "trajectory.t0"),
    (("trajectory",), {"type": "line", "start": [0.0, 0.0], "velocity": [101.0, 0.0]},
     "trajectory.velocity"),
    (("trajectory",), {"type": "circle", "center": [0.0, 0.0], "radius": 1.0,
                       "angular_speed": 1e3}, "trajectory.angular_speed"),
    (("controller", "gains", "k2"), 1e308, "controller.gains.k2"),
    (("plant", "uncertainty", "friction", "b_m"), 1e12, "plant.uncertainty.friction.b_m"),
    (("plant", "uncertainty", "friction", "coulomb_eps"), 1e-308,
     "plant.uncertainty.friction.coulomb_eps"),
    (("plant", "sensor_noise", "theta"), 1e200, "plant.sensor_noise.theta"),
]


def test_values_beyond_the_limits_are_one_named_error():
    for path, value, key in BEYOND:
        data = _p2p()
        _get(data, path[:-1])[path[-1]] = value
        message = _parse(data)
        assert message is not None and message.startswith(f"{key}: "), (path, value, message)
        assert "\n" not in message
    # the leader's path over the whole run: 50 m/s for 300 s ends 15 km away; for 100 s, 5 km
    data = _p2p()
    data["trajectory"] = {"type": "line", "start": [0.0, 0.0], "velocity": [50.0, 0.0]}
    data["duration"] = 300.0
    assert _parse(data).startswith("trajectory.velocity: a path that reaches")
    data["duration"] = 100.0
    assert parse_scenario(data).trajectory.velocity == (50.0, 0.0)


def _cli(doc: dict) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.yaml"
        path.write_text(yaml.safe_dump(doc))
        return subprocess.run([sys.executable, str(SIMULATE), str(path), "--json", "--quiet"],
                              capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120)


def test_cli_refuses_a_formation_beyond_the_distance_limit_without_warnings():
    data = _p2p()
    data["formation"]["side"] = 1.0e308
    proc = _cli(data)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: formation.side: ")


def test_cli_reports_a_diverged_run_as_one_line_naming_the_robot_and_the_time():
    """k1 = 1e6 is accepted (within LIMITS magnitude) but the loop diverges: one error line,
    exit 1, no numpy warning and no report."""
    data = _p2p()
    data["controller"]["gains"]["k1"] = 1.0e6
    data["duration"] = 1.0
    proc = _cli(data)
    assert proc.returncode == 1 and proc.stdout == "", proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    match = re.fullmatch(r"error: (robot_\d): the state or the command is not a finite number "
                         r"at t = ([0-9.]+) s \(the run diverged\)", lines[0])
    assert match and match[1] in NAMES and 0.0 < float(match[2]) < 1.0, lines[0]
