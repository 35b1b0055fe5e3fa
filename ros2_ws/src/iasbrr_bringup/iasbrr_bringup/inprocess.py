"""The in-process reference run: the whole team, leader and potential field in one process.

This is what `scripts/simulate.py` runs and what the distributed ROS system must reproduce. One
control period ``k`` does, in this order (the ROS nodes follow the same order):

1. measure every robot's state (true state plus seeded sensor noise);
2. evaluate the leader's reference at ``t_k`` and, with obstacles, the potential-field shifts
   (`obstacle_field.potential.field_step`), computed from the measured positions, leader
   reference and obstacle positions of period ``k-1`` (zero at ``k = 0``): the obstacle node
   works one period behind, off the critical path of the distributed lockstep loop;
3. every controller computes ``u_k`` (`iasbrr_control.ihsmc`), saturated per motor;
4. the plant integrates ``[t_k, t_k+1)`` with ``u_k`` held (`iasbrr_sim.plant.team_rk4`).

The loop runs in numba, in chunks of about one simulated second so that progress can be shown.
Logs are indexed (step, robot, ...) with the state logged before ``u_k`` is applied.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numba
import numpy as np

from iasbrr_control.ihsmc import D_XI, DIAG_NAMES, N_DIAG, ihsmc_team_centralised
from iasbrr_control.laws import robot_controller, team_distributed
from iasbrr_control.uncertainty import xi_true
from iasbrr_sim.model import STATE_THETA, STATE_X
from iasbrr_sim.omniwheel import Omniwheels, saturate_planar
from iasbrr_sim.plant import (disturbance_array, disturbance_torques, measurement_noise,
                              noise_generator, team_model_residual, team_rk4, true_params)
from obstacle_field.potential import STRATEGIES, field_step

from .metrics import estimation, summarise
from .scenario import Scenario

__all__ = ["RunResult", "TeamSetup", "lumped_uncertainty", "build_setup", "team_control", "simulate", "summary",
           "save"]


@dataclass
class RunResult:
    """Time series of a run; ``steps_done < steps`` when it stopped early (a fall)."""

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

    @property
    def xi_hat(self) -> np.ndarray:
        """(N, n, 2) the estimator's output per robot and plane."""
        return self.diag[..., D_XI]


def lumped_uncertainty(sc: Scenario, diag: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """xi_true (N, n, 2) of a run of ``sc`` from its diagnostics and model residuals, in the
    slot of the scenario's law (`iasbrr_control.uncertainty`)."""
    c = sc.controller
    gains = c.gains.as_array() if c.law == "ihsmc" else c.bsmc.as_array()
    return xi_true(c.law, gains, sc.graph.S, diag, residual,
                   centralised=c.solve == "centralised")


@dataclass
class TeamSetup:
    """Everything the kernels need, as arrays, built once from a scenario."""

    true_params: np.ndarray     # (n, 2, N_PARAM)
    nominal_params: np.ndarray  # (n, 2, N_PARAM)
    gyro: np.ndarray            # (n,)
    planar_to_motor: np.ndarray # (n, 3, 2)
    tau_max: np.ndarray         # (n,)
    law: int                    # iasbrr_control.laws.LAWS code
    gains: np.ndarray
    learner: int                # iasbrr_control.learners.LEARNERS code
    learner_p: np.ndarray       # (n, 2, n_params) initial estimator parameters
    learner_rates: np.ndarray
    leakage: float
    sigma_min: float
    dims: np.ndarray
    input_scale: np.ndarray
    pulses: np.ndarray
    field_params: np.ndarray
    field_strategy: int
    obstacle_radii: np.ndarray


def build_setup(sc: Scenario) -> TeamSetup:
    n = sc.n
    robot_true = true_params(sc.nominal, sc.uncertainty)
    drive = Omniwheels(sc.nominal.planes[0].r_k, sc.nominal.planes[0].r_w, sc.nominal.alpha)
    c = sc.controller
    robots = [robot_controller(c.name, c.gains, c.bsmc, c.orfbls, c.bls, sc.seed, i)
              for i in range(n)]
    est = robots[0].learner
    has_field = sc.field is not None
    return TeamSetup(
        true_params=np.repeat(robot_true.as_array()[None], n, axis=0),
        nominal_params=np.repeat(sc.nominal.as_array()[None], n, axis=0),
        gyro=np.full(n, sc.uncertainty.gyro_momentum),
        planar_to_motor=np.repeat(drive.planar_to_motor[None], n, axis=0),
        tau_max=np.full(n, sc.nominal.tau_max),
        law=robots[0].law, gains=robots[0].gains, learner=est.code,
        learner_p=np.array([r.learner.p for r in robots]), learner_rates=est.rates,
        leakage=est.leakage, sigma_min=est.sigma_min, dims=est.dims,
        input_scale=est.input_scale,
        pulses=disturbance_array(sc.uncertainty.disturbances),
        field_params=sc.field.as_array() if has_field else np.zeros(1),
        field_strategy=STRATEGIES[sc.field.strategy] if has_field else -1,
        obstacle_radii=np.array([o.radius for o in sc.obstacles], dtype=float).reshape(-1))


@numba.njit(cache=True)
def team_control(centralised, law, gains, s_nom, p2m, tau_max, meas, v_prev, nb_est, offsets, A,
                 b, S, leader, learner, lp, ly, rates, leakage, sigma_min, input_scale, dims, dt,
                 first, ctrl_mem, u, motors, diag):
    """Step 3 of a period: every robot's command, in the scenario's solve form."""
    if centralised:
        ihsmc_team_centralised(gains, s_nom, p2m, tau_max, meas, offsets, S, leader, learner,
                               lp, ly, rates, leakage, sigma_min, input_scale, dims, dt, u,
                               motors, diag)
    else:
        team_distributed(law, gains, s_nom, p2m, tau_max, meas, v_prev, nb_est, offsets, A, b,
                         leader, learner, lp, ly, rates, leakage, sigma_min, input_scale, dims, dt,
                         first, ctrl_mem, u, motors, diag)


@numba.njit(cache=True)
def _run_chunk(k0, k1, dt, n_sub, fall_limit, centralised, law, learner, st, s_true, s_nom,
               gyro, p2m, tau_max, gains, A, b, S, f_static, leader_ref, obstacles, obs_radii,
               field_strategy, field_params, pulses, noise, lp, ly, rates, leakage,
               sigma_min, input_scale, dims, v_prev, nb_est, ctrl_mem, positions, robot_filters,
               leader_filter, log_state, log_u, log_motor, log_diag, log_ref, log_target,
               log_leader, log_resid):
    """Advance the team from step k0 to k1; returns the first step not done (a fall stops)."""
    n = st.shape[0]
    meas = np.empty_like(st)
    offsets = np.zeros((n, 3, 2))
    leader = np.empty((3, 2))
    u = np.zeros((n, 2))
    motors = np.zeros((n, 3))
    diag = np.zeros((n, 2, N_DIAG))
    tau_ext = np.zeros((n, 2, 2))
    k1b, k2b, k3b, k4b, tmp = (np.empty_like(st), np.empty_like(st), np.empty_like(st),
                               np.empty_like(st), np.empty_like(st))
    raw = np.empty((n, 2))
    raw_l = np.empty(2)
    for k in range(k0, k1):
        t = k * dt
        nk = noise[k - k0]
        for i in range(n):
            for p in range(2):
                offsets[i, 0, p] = f_static[i, p]
                offsets[i, 1, p] = 0.0
                offsets[i, 2, p] = 0.0
                for j in range(4):
                    meas[i, p, j] = st[i, p, j] + nk[i, p, j]
        leader[:] = leader_ref[k]
        if field_strategy >= 0:
            if k > 0:       # the field reacts to the previous period's measurements
                field_step(field_strategy, leader_ref[k - 1, 0], positions, obstacles[k - 1],
                           obs_radii, field_params, dt, robot_filters, leader_filter, raw,
                           raw_l)
            for i in range(n):
                positions[i, 0] = meas[i, 0, STATE_X]
                positions[i, 1] = meas[i, 1, STATE_X]
            leader += leader_filter
            for i in range(n):
                offsets[i] += robot_filters[i]
        team_control(centralised, law, gains, s_nom, p2m, tau_max, meas, v_prev, nb_est, offsets,
                     A, b, S, leader, learner, lp, ly, rates, leakage, sigma_min, input_scale, dims,
                     dt, k == 0, ctrl_mem, u, motors, diag)
        for i in range(n):
            saturate_planar(u[i], p2m[i], tau_max[i], motors[i])     # the plant's own limit
        log_state[k] = st
        log_u[k] = u
        log_motor[k] = motors
        log_diag[k] = diag
        log_leader[k] = leader
        for i in range(n):
            for p in range(2):
                log_ref[k, i, p] = leader[0, p] + offsets[i, 0, p]
                log_target[k, i, p] = leader_ref[k, 0, p] + f_static[i, p]
        disturbance_torques(t, pulses, 0, tau_ext)
        team_model_residual(s_true, s_nom, gyro, st, u, tau_ext, log_resid[k])
        team_rk4(s_true, gyro, st, u, tau_ext, dt, n_sub, k1b, k2b, k3b, k4b, tmp)
        for i in range(n):
            for p in range(2):
                th = st[i, p, STATE_THETA]
                if not (abs(th) < fall_limit):        # also catches NaN
                    return k + 1
    return k1


def simulate(sc: Scenario, *, progress: Callable[[int, int, float], None] | None = None,
             chunk_s: float = 1.0) -> RunResult:
    """Run a scenario in one process; ``progress(k, steps, wall_s)`` is called per chunk."""
    setup = build_setup(sc)
    n, N, dt = sc.n, sc.steps, sc.dt
    t = np.arange(N) * dt
    x_d, v_d, a_d = sc.trajectory.sample(t)
    leader_ref = np.ascontiguousarray(np.stack([x_d, v_d, a_d], axis=1))
    k_obs = len(sc.obstacles)
    obstacles = np.zeros((N, k_obs, 2))
    for j, obstacle in enumerate(sc.obstacles):
        obstacles[:, j] = obstacle.positions(t)
    st = sc.initial_states.copy()
    log_state = np.zeros((N, n, 2, 4))
    log_u = np.zeros((N, n, 2))
    log_motor = np.zeros((N, n, 3))
    log_diag = np.zeros((N, n, 2, N_DIAG))
    log_ref = np.zeros((N, n, 2))
    log_target = np.zeros((N, n, 2))
    log_leader = np.zeros((N, 3, 2))
    log_resid = np.zeros((N, n, 2, 2))
    lp = setup.learner_p.copy()
    ly = np.zeros((n, 2))
    v_prev = np.zeros((n, 2))
    nb_est = np.zeros((n, 2))
    ctrl_mem = np.zeros((n, 2, 2))
    positions = np.zeros((n, 2))          # last period's measured positions, for the field
    robot_filters = np.zeros((n, 3, 2))
    leader_filter = np.zeros((3, 2))
    noise_rngs = [noise_generator(sc.seed, i) for i in range(n)]
    chunk = max(1, int(round(chunk_s / dt)))
    start = time.perf_counter()
    k, done = 0, 0
    while k < N:
        k_end = min(N, k + chunk)
        noise = np.ascontiguousarray(np.stack(
            [measurement_noise(rng, sc.sensor_noise, k_end - k) for rng in noise_rngs], axis=1))
        done = _run_chunk(
            k, k_end, dt, sc.plant_substeps, sc.fall_limit,
            sc.controller.solve == "centralised", setup.law, setup.learner, st,
            setup.true_params, setup.nominal_params, setup.gyro, setup.planar_to_motor,
            setup.tau_max, setup.gains, sc.graph.A, sc.graph.b, sc.graph.S, sc.offsets,
            leader_ref, obstacles, setup.obstacle_radii, setup.field_strategy,
            setup.field_params, setup.pulses, noise, lp, ly, setup.learner_rates,
            setup.leakage, setup.sigma_min, setup.input_scale, setup.dims, v_prev, nb_est,
            ctrl_mem,
            positions, robot_filters, leader_filter, log_state, log_u, log_motor, log_diag, log_ref, log_target,
            log_leader, log_resid)
        if progress is not None:
            progress(done, N, time.perf_counter() - start)
        if done < k_end:
            break
        k = k_end
    wall = time.perf_counter() - start
    m = done
    return RunResult(scenario=sc, t=t[:m], state=log_state[:m], u=log_u[:m],
                     motors=log_motor[:m], diag=log_diag[:m], reference=log_ref[:m],
                     target=log_target[:m], leader=log_leader[:m], obstacles=obstacles[:m],
                     steps_done=m, wall_time_s=wall, fell=m < N,
                     model_residual=log_resid[:m],
                     xi_true=lumped_uncertainty(sc, log_diag[:m], log_resid[:m]))


def summary(result: RunResult, mode: str = "inprocess") -> dict:
    """The ``--json`` metrics object of a run (`metrics.summarise`)."""
    sc = result.scenario
    report = summarise(
        scenario=sc.name, controller=sc.controller.name, mode=mode, names=sc.robot_names,
        t=result.t, position=result.state[:, :, :, STATE_X], reference=result.reference,
        target=result.target, tilt=result.state[:, :, :, STATE_THETA],
        obstacles=result.obstacles,
        obstacle_radii=np.array([o.radius for o in sc.obstacles], dtype=float).reshape(-1)
        + sc.nominal.body_radius, steps=result.steps_done, wall_time_s=result.wall_time_s,
        fell=result.fell, u=result.u)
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
