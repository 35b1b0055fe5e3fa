"""Shared helpers and fixtures data of the tests (not a test module)."""
import time
from pathlib import Path

from iasbrr_common.topics import step_of

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / 'ros2_ws' / 'src'
PACKAGES = ('iasbrr_common', 'iasbrr_sim', 'formation_leader', 'obstacle_field', 'iasbrr_control',
            'iasbrr_recording', 'iasbrr_bringup', 'iasbrr_studies')

# Noise, a disturbance pulse, an obstacle in reach from the start and a chain graph: every path
# through the nodes that must agree bit for bit with the in-process kernels.
BUSY = {
    "duration": 1.0,
    "graph": {"edges": [["robot_1", "robot_2"], ["robot_2", "robot_3"]], "pinned": ["robot_1"]},
    "plant": {"preset": "kugle", "sensor_noise": {"x": 1e-4, "theta": 1e-4, "v": 1e-4,
                                                  "omega": 1e-4},
              "uncertainty": {"body_mass": 0.1, "gyro_momentum": 0.3, "disturbances": [
                  {"robot": "robot_2", "plane": "y", "target": "body", "start": 0.2,
                   "duration": 0.3, "torque": 0.5}]}},
    "obstacles": {"field": {"strategy": "independent"},
                  "list": [{"name": "post", "position": [1.1, 0.35], "radius": 0.2},
                           {"name": "cart", "position": [-0.6, 1.3], "radius": 0.2,
                            "motion": "linear", "velocity": [0.0, -0.3]}]},
}


def assert_gradient_matches_central_differences(output, grad, p, h=1e-6, label=""):
    """``grad`` (analytic dy/dp at ``p``) against central differences of ``output(p)``;
    returns the finite-difference vector."""
    import numpy as np
    fd = np.empty(p.shape[0])
    for j in range(p.shape[0]):
        pp = p.copy()
        pp[j] += h
        yp = output(pp)
        pp[j] = p[j] - h
        fd[j] = (yp - output(pp)) / (2 * h)
    err = np.abs(grad - fd)
    worst = int(np.argmax(err - 1e-6 * np.abs(fd)))
    assert np.all(err <= 1e-7 + 1e-6 * np.abs(fd)), (
        f"{label}: worst index {worst}: analytic {grad[worst]}, fd {fd[worst]}")
    return fd


def alive(pid: int) -> bool:
    """True while process ``pid`` exists (signal 0 probes without sending anything)."""
    import os
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def random_own_state(rng, scale=1.0):
    """A robot's measured state (2 planes x [x, theta, v, omega]) near upright, for algebra
    tests."""
    import numpy as np
    from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X
    own = np.zeros((2, 4))
    own[:, STATE_X] = rng.uniform(-1, 1, 2) * scale
    own[:, STATE_THETA] = rng.uniform(-0.05, 0.05, 2) * scale
    own[:, STATE_V] = rng.uniform(-0.5, 0.5, 2) * scale
    own[:, STATE_OMEGA] = rng.uniform(-0.2, 0.2, 2) * scale
    return own


def random_neighbourhood(rng):
    """Robot i with two weighted in-neighbours, pinned (b_i = 0.8), with moving offsets and
    leader: ``(own, offset, nb_w, pin, nb_state, nb_accel, nb_offset, leader)`` for the laws'
    one-step algebra tests."""
    import numpy as np
    own = random_own_state(rng, 0.2)
    offset = rng.uniform(-0.5, 0.5, (3, 2))
    nb_w = np.array([0.3, 0.2])
    nb_state = np.array([random_own_state(rng, 0.2) for _ in range(2)])
    nb_accel = rng.uniform(-0.3, 0.3, (2, 2))
    nb_offset = rng.uniform(-0.5, 0.5, (2, 3, 2))
    leader = rng.uniform(-0.5, 0.5, (3, 2))
    return own, offset, nb_w, 0.8, nb_state, nb_accel, nb_offset, leader


class ClockWatch:
    """Follows /clock of the run from the test process (the run's progress in sim steps)."""

    def __init__(self, dt_ns: int):
        import rclpy
        from rosgraph_msgs.msg import Clock
        from iasbrr_common.ros_io import qos_profile
        from iasbrr_common.topics import CLOCK_TOPIC, STEP_QOS
        self.rclpy = rclpy
        self.dt_ns = dt_ns
        rclpy.init()
        self.node = rclpy.create_node("crash_probe")
        self.step = -1
        self.node.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, qos_profile(STEP_QOS))

    def _on_clock(self, msg):
        self.step = max(self.step, step_of(msg.clock.sec, msg.clock.nanosec, self.dt_ns))

    def wait_for(self, step: int, launch, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while self.step < step:
            assert time.monotonic() < deadline, f"run did not reach step {step}"
            self.spin(0.05)
            launch.poll()

    def spin(self, seconds: float) -> None:
        """Take /clock messages for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while True:
            left = deadline - time.monotonic()
            self.rclpy.spin_once(self.node, timeout_sec=max(0.0, min(0.05, left)))
            if time.monotonic() >= deadline:
                return

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()


# --------------------------------------------------------------------------- property tests
PROFILE_ENV = 'IASBRR_HYPOTHESIS_PROFILE'     # "suite" (default) or "fuzz" (scripts/fuzz.py)
FUZZ_FACTOR = 3                               # fuzz: examples per run, times the suite's
REGRESSIONS = ROOT / 'tests' / 'regressions'


def examples(n: int) -> int:
    """A property test's example count: ``n`` in the suite, FUZZ_FACTOR times that when fuzzing
    (the profiles are in tests/conftest.py)."""
    import os
    return n * (FUZZ_FACTOR if os.environ.get(PROFILE_ENV) == 'fuzz' else 1)


def _yaml():
    """A safe YAML dumper and loader that also keep tuples (arguments compare with them)."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    class Loader(yaml.SafeLoader):
        pass

    tag = 'tag:yaml.org,2002:python/tuple'
    Dumper.add_representer(tuple, lambda d, v: d.represent_sequence(tag, v))
    Loader.add_constructor(
        tag, lambda loader, node: tuple(loader.construct_sequence(node, deep=True)))
    return yaml, Dumper, Loader


def save_regression(nodeid: str, kwargs: dict, note: str) -> Path:
    """Write one failing example as tests/regressions/<test>-<hash>.yaml (replayed by
    tests/test_regressions.py); returns the path (the same example, the same file)."""
    import hashlib
    yaml, Dumper, _ = _yaml()
    module, _, test = nodeid.partition('::')
    test = test.split('[')[0]
    body = yaml.dump({'test': f'{Path(module).stem}::{test}', 'kwargs': kwargs}, Dumper=Dumper,
                     sort_keys=False, allow_unicode=False, width=100)
    digest = hashlib.sha1(body.encode()).hexdigest()[:10]
    REGRESSIONS.mkdir(exist_ok=True)
    path = REGRESSIONS / f'{test}-{digest}.yaml'
    path.write_text('# ' + ' '.join(note.split()) + '\n' + body)
    return path


def load_regression(path: Path) -> tuple[str, str, dict]:
    """(module, test function, keyword arguments) of a saved regression case."""
    yaml, _, Loader = _yaml()
    case = yaml.load(path.read_text(), Loader=Loader)
    module, _, test = case['test'].partition('::')
    return module, test, case['kwargs']
