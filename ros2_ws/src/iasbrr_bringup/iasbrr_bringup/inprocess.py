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
The in-process reference run: the whole team, leader and potential field in one process.

This is what `scripts/simulate.py` runs and what the distributed ROS system must reproduce. One
control period ``k`` does, in this order (the ROS nodes follow the same order):

1. measure every robot's state (true state plus seeded sensor noise);
2. evaluate the leader's reference at ``t_k`` and, with obstacles, the potential-field shifts
   (`obstacle_field.potential.field_step`), computed from the measured positions, leader
   reference and obstacle positions of period ``k-1`` (zero at ``k = 0``): the obstacle node
   works one period behind, off the critical path of the distributed lockstep loop;
3. every controller computes ``u_k`` (`iasbrr_control.team.team_control`), saturated per motor;
4. the plant integrates ``[t_k, t_k+1)`` with ``u_k`` held (`iasbrr_sim.plant.team_rk4`, or
   the step of the scenario's `iasbrr_sim.backend`).

On the planar plant the loop runs in numba (`_run_chunk`, on the named bundles of `TeamSetup`);
on another plant (``plant.model: mujoco``) the same loop steps the backend's compiled team
(`_run_backend`, `iasbrr_sim.plant.team_step`). Both run in chunks of about one simulated
second so that progress can be shown.
Logs are indexed (step, robot, ...) with the state logged before ``u_k`` is applied.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import numba
import numpy as np

from iasbrr_control.bundles import Command, Graph, TeamController, TeamInputs
from iasbrr_control.ihsmc import D_XI, DIAG_NAMES, N_DIAG
from iasbrr_control.laws import robot_controller
from iasbrr_control.team import team_control, team_controller
from iasbrr_control.uncertainty import xi_true
from iasbrr_sim.backend import make_backend
from iasbrr_sim.model import STATE_THETA, STATE_X
from iasbrr_sim.omniwheel import saturate_planar
from iasbrr_sim.plant import (PlantSpec, Rk4Work, TeamPlant, disturbance_array,
                              disturbance_torques, measurement_noise, noise_generator,
                              team_model_residual, team_rk4, team_step, true_params)
from obstacle_field.potential import STRATEGIES, FieldState, centres, field_step

from .metrics import Tapes, estimation, summarise
from .scenario import Scenario

__all__ = ["RunResult", "TeamSetup", "lumped_uncertainty", "build_setup", "divergence",
           "plant_spec", "simulate", "summary", "save"]


@dataclass
class RunResult:
    """Time series of a run; ``steps_done < steps`` when it stopped early (a fall, `diverged`)."""

    scenario: Scenario
    t: np.ndarray            # (N,) [s]
    state: np.ndarray        # (N, n, 2, 4) true state [x, theta, v, omega] per plane
    u: np.ndarray            # (N, n, 2) applied planar torques [N m]
    motors: np.ndarray       # (N, n, 3) motor torques [N m]
    diag: np.ndarray         # (N, n, 2, N_DIAG) controller internals (ihsmc.DIAG_NAMES)
    reference: np.ndarray    # (N, n, 2) reference tracked, incl. field shifts [m]
    target: np.ndarray       # (N, n, 2) formation target x_L + f_i, no shifts [m]
    leader: np.ndarray       # (N, 3, 2) leader [x, v, a] incl. its field shift
    obstacles: np.ndarray    # (N, k, 2) obstacle centres [m]
    steps_done: int
    wall_time_s: float
    fell: bool
    # (N, n, 2, 2) [d_theta, d_x] per plane: what the nominal model misses at the applied u
    # (`iasbrr_sim.plant.team_model_residual`); None when the run did not record it
    model_residual: np.ndarray | None = None
    # (N, n, 2) the lumped uncertainty the estimate should cancel (`lumped_uncertainty`)
    xi_true: np.ndarray | None = None
    # (robot name, sim time [s]) of the first state or command that is not a finite number: the
    # run diverged (it stopped there, like a fall); None when every value stayed finite
    diverged: tuple[str, float] | None = None

    @property
    def xi_hat(self) -> np.ndarray:
        """(N, n, 2) the estimator's output per robot and plane."""
        return self.diag[..., D_XI]


def lumped_uncertainty(sc: Scenario, diag: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """
    Return xi_true (N, n, 2) of a run of ``sc`` from its diagnostics and model residuals.

    In the slot of the scenario's law (`iasbrr_control.uncertainty`).
    """
    c = sc.controller
    gains = c.gains.as_array() if c.law == "ihsmc" else c.bsmc.as_array()
    return xi_true(c.law, gains, sc.graph.S, diag, residual,
                   centralised=c.solve == "centralised")


class Field(NamedTuple):
    """The potential field as the run's kernel takes it."""

    strategy: int            # obstacle_field.potential.STRATEGIES code; -1: no field
    params: np.ndarray       # FieldConfig.as_array
    radii: np.ndarray        # (k,) obstacle radii [m]
    positions: np.ndarray    # (n, 2) last period's measured positions, in place
    state: FieldState


class Course(NamedTuple):
    """The references of the whole run, per step."""

    offsets: np.ndarray      # (n, 2) formation offsets f_i [m]
    leader: np.ndarray       # (N, 3, 2) leader [x_L, v_L, a_L] without field shifts
    obstacles: np.ndarray    # (N, k, 2) obstacle centres [m]


class Logs(NamedTuple):
    """What the run's kernel logs per step (the `RunResult` arrays of the same names)."""

    state: np.ndarray
    u: np.ndarray
    motors: np.ndarray
    diag: np.ndarray
    reference: np.ndarray
    target: np.ndarray
    leader: np.ndarray
    residual: np.ndarray     # RunResult.model_residual

    @classmethod
    def zeros(cls, steps: int, n: int) -> Logs:
        """Return the logs of ``steps`` periods of ``n`` robots."""
        return cls(np.zeros((steps, n, 2, 4)), np.zeros((steps, n, 2)), np.zeros((steps, n, 3)),
                   np.zeros((steps, n, 2, N_DIAG)), np.zeros((steps, n, 2)),
                   np.zeros((steps, n, 2)), np.zeros((steps, 3, 2)), np.zeros((steps, n, 2, 2)))


@dataclass
class TeamSetup:
    """Everything the run's kernel needs besides the references, built once from a scenario."""

    plant: TeamPlant             # its state starts at the scenario's initial states
    controller: TeamController   # fresh: initial estimator weights, zero law state
    field: Field


def build_setup(sc: Scenario) -> TeamSetup:
    """Return the bundles of a run of ``sc`` at its start."""
    n = sc.n
    c = sc.controller
    robots = [robot_controller(c.name, c.gains, c.bsmc, c.orfbls, c.bls, sc.seed, i)
              for i in range(n)]
    robot_true = true_params(sc.nominal, sc.uncertainty)
    plant = TeamPlant(np.repeat(robot_true.as_array()[None], n, axis=0),
                      np.full(n, sc.uncertainty.gyro_momentum),
                      disturbance_array(sc.uncertainty.disturbances), sc.plant_substeps,
                      sc.fall_limit, sc.initial_states.copy())
    graph = Graph(sc.graph.A, sc.graph.b, sc.graph.S)
    controller = team_controller(robots, sc.nominal, sc.dt, c.solve == "centralised", graph)
    has_field = sc.field is not None
    field = Field(STRATEGIES[sc.field.strategy] if has_field else -1,
                  sc.field.as_array() if has_field else np.zeros(1),
                  np.array([o.radius for o in sc.obstacles], dtype=float).reshape(-1),
                  np.zeros((n, 2)), FieldState.zeros(n))
    return TeamSetup(plant, controller, field)


class Period(NamedTuple):
    """The buffers of one control period, allocated once per run."""

    inputs: TeamInputs       # measured states, offsets (incl. field shifts), leader
    out: Command             # u (saturated per motor), motor torques, diagnostics
    tau_ext: np.ndarray      # (n, 2, 2) external torques of the period (`disturbance_torques`)


@numba.njit(cache=True)
def _new_period(n):
    """Return the `Period` buffers of a team of ``n`` robots."""
    return Period(TeamInputs(np.zeros((n, 2, 4)), np.zeros((n, 3, 2)), np.zeros((3, 2))),
                  Command(np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, 2, N_DIAG))),
                  np.zeros((n, 2, 2)))


@numba.njit(cache=True)
def _control_period(k, nk, st, ctrl, field, course, logs, period):
    """
    Do steps 1-3 of period k (module docstring) and its logs; the command is in ``period.out.u``.

    nk (n, 2, 4) the period's measurement noise, st (n, 2, 4) the true state.
    """
    law = ctrl.law
    dt = law.dt
    p2m, tau_max = law.planar_to_motor, law.tau_max
    f_static, leader_ref, obstacles = course.offsets, course.leader, course.obstacles
    positions, shifts = field.positions, field.state
    meas, offsets, leader = period.inputs
    out = period.out
    u, motors = out.u, out.motors
    n = st.shape[0]
    for i in range(n):
        for p in range(2):
            offsets[i, 0, p] = f_static[i, p]
            offsets[i, 1, p] = 0.0
            offsets[i, 2, p] = 0.0
            for j in range(4):
                meas[i, p, j] = st[i, p, j] + nk[i, p, j]
    leader[:] = leader_ref[k]
    if field.strategy >= 0:
        if k > 0:       # the field reacts to the previous period's measurements
            field_step(field.strategy, leader_ref[k - 1, 0], positions, obstacles[k - 1],
                       field.radii, field.params, dt, shifts)
        for i in range(n):
            positions[i, 0] = meas[i, 0, STATE_X]
            positions[i, 1] = meas[i, 1, STATE_X]
        leader += shifts.leader_filter        # eq. (42), with the filtered shifts
        for i in range(n):
            offsets[i] += shifts.robot_filters[i]
    team_control(ctrl, period.inputs, k == 0, out)
    for i in range(n):      # the plant's own limit
        saturate_planar(u[i], p2m[i], tau_max[i], motors[i])
    logs.state[k] = st
    logs.u[k] = u
    logs.motors[k] = motors
    logs.diag[k] = out.diag
    logs.leader[k] = leader
    log_ref, log_target = logs.reference, logs.target
    for i in range(n):
        for p in range(2):
            log_ref[k, i, p] = leader[0, p] + offsets[i, 0, p]
            log_target[k, i, p] = leader_ref[k, 0, p] + f_static[i, p]


@numba.njit(cache=True)
def _fell(st, fall_limit):
    """Return whether a robot's tilt reached ``fall_limit`` (also catches NaN)."""
    for i in range(st.shape[0]):
        for p in range(2):
            if not (abs(st[i, p, STATE_THETA]) < fall_limit):
                return True
    return False


@numba.njit(cache=True)
def _run_chunk(k0, k1, noise, plant, ctrl, field, course, logs):
    """
    Advance the planar team from step k0 to k1; return the first step not done (a fall stops).

    The fused run of the planar plant: `_control_period` then `plant.team_rk4` in one compiled
    loop. noise (k1 - k0, n, 2, 4) the measurement noise of these steps; plant a `TeamPlant`,
    ctrl a `bundles.TeamController`, field a `Field`, course a `Course`, logs `Logs`.
    """
    st = plant.state
    period = _new_period(st.shape[0])
    u, tau_ext = period.out.u, period.tau_ext
    work = Rk4Work(np.empty_like(st), np.empty_like(st), np.empty_like(st), np.empty_like(st),
                   np.empty_like(st))
    for k in range(k0, k1):
        _control_period(k, noise[k - k0], st, ctrl, field, course, logs, period)
        disturbance_torques(k * ctrl.law.dt, plant.pulses, 0, tau_ext)
        team_model_residual(plant.params, ctrl.law.P_nom, plant.gyro, st, u, tau_ext,
                            logs.residual[k])
        team_rk4(plant.params, plant.gyro, st, u, tau_ext, ctrl.law.dt, plant.substeps, work)
        if _fell(st, plant.fall_limit):
            return k + 1
    return k1


def divergence(sc: Scenario, state: np.ndarray, u: np.ndarray,
               final: np.ndarray) -> tuple[str, float] | None:
    """
    Return the robot and the time of the first non-finite value of a run, or None.

    ``state`` (m, n, 2, 4) and ``u`` (m, n, 2) are the logged periods, ``final`` (n, 2, 4) the
    state after the last of them (at ``m * dt``).
    """
    bad = ~(np.isfinite(state).all(axis=(2, 3)) & np.isfinite(u).all(axis=2))
    if bad.any():
        k, i = np.argwhere(bad)[0]
        return sc.robot_names[i], float(k * sc.dt)
    after = ~np.isfinite(final).all(axis=(1, 2))
    if after.any():
        return sc.robot_names[int(after.argmax())], float(len(state) * sc.dt)
    return None


class BackendPlant(NamedTuple):
    """A backend's team as `_run_backend` steps it, with the run's disturbances and fall limit."""

    team: tuple              # the backend's ``team`` bundle (`iasbrr_sim.plant.team_step`)
    pulses: np.ndarray       # TeamPlant.pulses
    fall_limit: float        # TeamPlant.fall_limit


@numba.njit(cache=True)
def _run_backend(k0, k1, noise, plant, ctrl, field, course, logs):
    """
    Advance the team on any `iasbrr_sim.backend` plant from step k0 to k1, as `_run_chunk`.

    plant a `BackendPlant`: the compiled control period, then the backend's step
    (`iasbrr_sim.plant.team_step`); the same order of operations and the same logs. Returns
    the first step not done (a fall stops).
    """
    st = plant.team.state
    period = _new_period(st.shape[0])
    u, tau_ext = period.out.u, period.tau_ext
    for k in range(k0, k1):
        _control_period(k, noise[k - k0], st, ctrl, field, course, logs, period)
        disturbance_torques(k * ctrl.law.dt, plant.pulses, 0, tau_ext)
        team_step(plant.team, u, tau_ext, logs.residual[k])
        logs.u[k] = u           # the command the plant applied
        if _fell(st, plant.fall_limit):
            return k + 1
    return k1


def plant_spec(sc: Scenario) -> PlantSpec:
    """Return the team the plant backend of ``sc`` simulates."""
    return PlantSpec(true_params(sc.nominal, sc.uncertainty), sc.nominal,
                     sc.uncertainty.gyro_momentum, sc.dt, sc.plant_substeps,
                     sc.initial_states.copy())


def simulate(sc: Scenario, *, progress: Callable[[int, int, float], None] | None = None,
             chunk_s: float = 1.0, stepwise: bool = False) -> RunResult:
    """
    Run a scenario in one process; ``progress(k, steps, wall_s)`` is called per chunk.

    The planar plant runs fused in `_run_chunk`; any other ``plant.model`` (or ``stepwise``)
    steps its `iasbrr_sim.backend`'s team between the control periods (`_run_backend`).
    """
    setup = build_setup(sc)
    backend = (make_backend(sc.plant_model, plant_spec(sc))
               if stepwise or sc.plant_model != "planar" else None)
    n, N, dt = sc.n, sc.steps, sc.dt
    t = np.arange(N) * dt
    x_d, v_d, a_d = sc.trajectory.sample(t)
    obstacles = centres(sc.obstacles, t)
    course = Course(sc.offsets, np.ascontiguousarray(np.stack([x_d, v_d, a_d], axis=1)),
                    obstacles)
    logs = Logs.zeros(N, n)
    stepped = (None if backend is None else
               BackendPlant(backend.team, setup.plant.pulses, setup.plant.fall_limit))
    noise_rngs = [noise_generator(sc.seed, i) for i in range(n)]
    chunk = max(1, int(round(chunk_s / dt)))
    start = time.perf_counter()
    k, done = 0, 0
    while k < N:
        k_end = min(N, k + chunk)
        noise = np.ascontiguousarray(np.stack(
            [measurement_noise(rng, sc.sensor_noise, k_end - k) for rng in noise_rngs], axis=1))
        if backend is None:
            done = _run_chunk(k, k_end, noise, setup.plant, setup.controller, setup.field,
                              course, logs)
        else:
            done = _run_backend(k, k_end, noise, stepped, setup.controller, setup.field,
                                course, logs)
        if progress is not None:
            progress(done, N, time.perf_counter() - start)
        if done < k_end:
            break
        k = k_end
    wall = time.perf_counter() - start
    final = setup.plant.state
    if backend is not None:
        final = backend.state.copy()
        backend.shutdown()
    m = done
    diverged = divergence(sc, logs.state[:m], logs.u[:m], final)
    return RunResult(scenario=sc, t=t[:m], state=logs.state[:m], u=logs.u[:m],
                     motors=logs.motors[:m], diag=logs.diag[:m], reference=logs.reference[:m],
                     target=logs.target[:m], leader=logs.leader[:m], obstacles=obstacles[:m],
                     steps_done=m, wall_time_s=wall, fell=m < N,
                     model_residual=logs.residual[:m], diverged=diverged,
                     xi_true=lumped_uncertainty(sc, logs.diag[:m], logs.residual[:m]))


def summary(result: RunResult, mode: str = "inprocess") -> dict:
    """Return the ``--json`` metrics object of a run (`metrics.summarise`)."""
    sc = result.scenario
    tapes = Tapes(
        t=result.t, position=result.state[:, :, :, STATE_X], reference=result.reference,
        target=result.target, tilt=result.state[:, :, :, STATE_THETA], u=result.u,
        obstacles=result.obstacles,
        obstacle_radii=np.array([o.radius for o in sc.obstacles], dtype=float).reshape(-1)
        + sc.nominal.body_radius)
    report = summarise(tapes, scenario=sc.name, controller=sc.controller.name, mode=mode,
                       names=sc.robot_names, steps=result.steps_done,
                       wall_time_s=result.wall_time_s, fell=result.fell)
    report["plant_model"] = sc.plant_model
    truth = result.xi_true
    if truth is not None:
        report["estimation"] = estimation(result.t, result.xi_hat, truth, sc.robot_names)
    return report


def save(result: RunResult, folder: str | Path) -> Path:
    """Write the time series as ``timeseries.npz`` (arrays named as the `RunResult` fields)."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "timeseries.npz"
    np.savez_compressed(path, t=result.t, state=result.state, u=result.u, motors=result.motors,
                        diag=result.diag, reference=result.reference, target=result.target,
                        leader=result.leader, obstacles=result.obstacles,
                        **({} if result.xi_true is None else
                           {"xi_true": result.xi_true, "xi_hat": result.xi_hat}),
                        **({} if result.model_residual is None else
                           {"model_residual": result.model_residual}),
                        robot_names=np.array(result.scenario.robot_names),
                        diag_names=np.array(DIAG_NAMES))
    return path
