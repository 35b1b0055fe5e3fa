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
Controller node of one robot: the distributed form of any `laws.CONTROLLERS` entry.

ORFBLs-IHSMC by default.

    ros2 run iasbrr_control controller_node --ros-args -r __ns:=/robot_2 --params-file run.yaml

Subscribes to its own state, the states and field corrections of exactly its in-neighbours
(a_ij > 0 in `formation_leader.graph`), and to the leader's reference and formation shift only
when pinned (b_i > 0). Lockstep: computes period k once every input stamped k is there.
Publishes the command and the controller's internals (S1-S3, xi_hat, u_eq/u_sw/u_xi, V); logs
the wall time of each law evaluation with the writing of its log rows and messages
(``compute_ns``). Wiring only: a period is two compiled calls (`node_period`: the inputs' bytes
into the arrays with the neighbours' acceleration estimates, then the law and the outgoing
messages), the realtime delay compensation between them; the law, the neighbours' acceleration
estimate and V are `laws.robot_law`, `lean.neighbour_accel_update` and `laws.lyapunov`, the
same code the in-process run calls.
"""

from __future__ import annotations

import time

import numpy as np
from sensor_msgs.msg import JointState

from iasbrr_common.cdr import Joint, JointCdr
from iasbrr_common.kernels import compiled, decoder, template_views
from iasbrr_common.params import build
from iasbrr_common.ros_io import IasbrrNode, Param, dataclass_params, run_node
from iasbrr_common.topics import (CMD_NAMES, STATE_SIZES, XY_SIZES, cmd_topic, diag_names,
                                  diag_topic, step_of)
from iasbrr_common.wiring import controller_inputs
from iasbrr_common.validate import at_most, non_negative
from iasbrr_sim.model import preset

from .bls import BlsConfig
from .bsmc import BsmcGains
from .bundles import Command, Neighbourhood
from .ihsmc import DIAG_NAMES, N_DIAG, IhsmcGains
from .laws import CONTROLLERS, nb_accel_options, robot_controller
from .node_period import NodeInputs, NodeOutputs, read_inputs, write_outputs
from .orfbls import OrfblsConfig
from .predictor import StatePredictor, extrapolate_rows, extrapolate_state

PARAMS = {
    "robot": Param(str, None, "robot name (also the namespace)"),
    "robot_index": Param(int, None, "index of the robot in the scenario (seeds its ORFBLs)"),
    "seed": Param(int, 0, "scenario seed"),
    "preset": Param(str, "kugle", "nominal model the controller uses (kugle or cmu)"),
    "controller": Param(str, "orfbls_ihsmc", "control law and estimator: "
                                             + ", ".join(CONTROLLERS)),
    "offset": Param("floats", None, "formation offset f_i [m]"),
    "pin": Param(float, 0.0, "b_i: weight of the leader's reference (0: not pinned) [-]"),
    "in_neighbours.names": Param("strings", (), "the robots this one receives from "
                                                "(a_ij > 0), in index order; none if unset"),
    "in_neighbours.weights": Param("floats", (), "a_ij of each in-neighbour, in that order "
                                                 "[-]"),
    "in_neighbours.offsets": Param("floats", (), "formation offset f_j of each in-neighbour, "
                                                 "flattened [x1, y1, x2, ...] [m]"),
    **dataclass_params(IhsmcGains, "gains", "IHSMC"),
    **dataclass_params(OrfblsConfig, "orfbls", "ORFBLs"),
    **dataclass_params(BsmcGains, "bsmc", "BSMC"),
    **dataclass_params(BlsConfig, "bls", "BLS/ORBLS"),
}
# Delay compensation (realtime only; see `predictor`). In lockstep every input is of the
# period computed and the predictor is never built: lockstep stays bit-identical.
PARAMS.update({
    "predictor.enable": Param(bool, True, "realtime: act on the state predicted over each "
                                          "input's age plus the command delay (lockstep: off)"),
    "predictor.cmd_delay": Param(int, -1, "command delay [periods]; -1: 1 + median age of "
                                          "the own state"),
    "predictor.residual_gain": Param(float, 0.3, "gain of the filtered model residual added "
                                                 "in each predicted period (0: pure model) "
                                                 "[-]"),
    "predictor.substeps": Param(int, 2, "RK4 sub-steps per predicted period"),
    "predictor.max_horizon": Param(float, 0.2, "longest prediction/extrapolation [s]; older "
                                               "inputs are moved this far only"),
})


class ControllerNode(IasbrrNode):
    def __init__(self, **options) -> None:
        super().__init__("controller", PARAMS, **options)
        p = self.params
        rc = robot_controller(p["controller"], build(IhsmcGains, p, "gains"),
                              build(BsmcGains, p, "bsmc"), build(OrfblsConfig, p, "orfbls"),
                              build(BlsConfig, p, "bls"), p["seed"], p["robot_index"])
        self.law, self.est = rc.bundle(preset(p["preset"]), self.dt), rc.learner
        self.P_nom = self.law.P_nom
        self.pin = p["pin"]
        self.nb_names = list(p["in_neighbours.names"])
        k = len(self.nb_names)
        at_most(k, "in_neighbours.names", "robots", f"{k} neighbours")
        nb_w = np.array(p["in_neighbours.weights"], dtype=float)
        nb_f = np.array(p["in_neighbours.offsets"], dtype=float)
        if nb_w.size != k or nb_f.size != 2 * k:
            raise ValueError(f"in_neighbours: {k} names need {k} weights and {2 * k} offset "
                             f"values, got {nb_w.size} and {nb_f.size}")
        # Every array the period's kernels read or write is made here, filled in place.
        self.nbh = Neighbourhood(self.pin, np.zeros((3, 2)), nb_w, np.zeros((k, 2, 4)),
                                 np.zeros((k, 2)), np.zeros((k, 3, 2)))
        self.io = NodeInputs(np.zeros((2, 4)), np.zeros((3, 2)),
                             np.asarray(p["offset"], dtype=float), self.nbh, nb_f.reshape(k, 2),
                             np.zeros((k, 2)), np.full(k, -1, dtype=np.int64),
                             *nb_accel_options(self.law.code, self.law.gains), self.P_nom,
                             self.dt, decoder(self.dt_ns))
        self.own, self.own_offset = self.io.own, self.io.own_offset
        self.diag_labels = diag_names(DIAG_NAMES)
        self.msg_cmd, cmd_at = JointCdr(CMD_NAMES).template((0, 0, len(CMD_NAMES)))
        self.msg_diag, diag_at = JointCdr(self.diag_labels).template(
            (len(self.diag_labels), 0, 0))
        self.out = NodeOutputs(
            Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG))),
            np.zeros((self.steps, 2)), np.zeros((self.steps, 3)),
            np.zeros((self.steps, 2, N_DIAG)), *template_views(self.msg_cmd),
            *template_views(self.msg_diag),
            np.array([cmd_at[2], diag_at[0]]), self.dt_ns)
        self.log_compute_ns = np.zeros(self.steps, dtype=np.int64)
        robot = p["robot"]
        required = controller_inputs(robot, self.nb_names, pinned=self.pin > 0)
        self.input_names = list(required)
        # Compile (or load) the kernels now, not in the first control period.
        self.read_inputs = compiled(read_inputs, self.io, tuple(
            JointCdr(()).encode(0, 0, *(np.zeros(n) for n in _sizes(name)))
            for name in self.input_names))
        self.write_outputs = compiled(write_outputs, self.law, self.est, self.io, self.out, 0)
        self.subscribe_inputs(required, raw=True)
        self.pub_cmd = self.create_publisher(JointState, cmd_topic(robot), self.qos)
        self.pub_diag = self.create_publisher(JointState, diag_topic(robot), self.qos)
        # Delay compensation, built (and its kernel loaded) before period 0; None in lockstep.
        self._pred = self._build_predictor()
        self._pred_last_k = -1
        self.step_inputs(required, self.compute)

    def compute(self, k: int, msgs: dict) -> None:
        bad = self.read_inputs(self.io, self.raw_inputs(msgs, self.input_names))
        if bad >= 0:
            raise ValueError(f"input {self.input_names[bad]}: not a JointState of the "
                             f"expected sizes")
        if self.held_now:                       # realtime, a link lost: held, at rest
            for j, name in enumerate(self.nb_names):
                if f"state:{name}" in self.held_now:
                    self.nbh.accel[j] = 0.0
        if self._pred is not None:              # realtime delay compensation (never lockstep)
            own, own_offset, leader = self.own, self.own_offset, self.nbh.leader
            own[:], own_offset[:], leader[:] = self._compensate(
                k, msgs, own.copy(), own_offset.copy(), leader.copy())
        start = time.perf_counter_ns()
        self.write_outputs(self.law, self.est, self.io, self.out, k)
        self.log_compute_ns[k] = time.perf_counter_ns() - start
        self.pub_cmd.publish(self.msg_cmd.tobytes())
        self.pub_diag.publish(self.msg_diag.tobytes())
        if k + 1 == self.steps:
            out = self.out
            self.save_log(u=out.log_u, motors=out.log_motors, diag=out.log_diag,
                          compute_ns=self.log_compute_ns, **self.timing_report())
            self.finish([self.pub_cmd, self.pub_diag])

    def _build_predictor(self) -> StatePredictor | None:
        """Return the delay compensation; ``None`` in lockstep or when disabled."""
        p = self.params
        if p["mode"] != "realtime" or not p["predictor.enable"]:
            return None
        non_negative(p["predictor.max_horizon"], "predictor.max_horizon")
        return StatePredictor(
            self.P_nom, self.dt, substeps=p["predictor.substeps"],
            cmd_delay=None if p["predictor.cmd_delay"] < 0 else p["predictor.cmd_delay"],
            residual_gain=p["predictor.residual_gain"])

    def _compensate(self, k: int, msgs: dict, own, own_offset, leader):
        """
        Move every input to period k + d, when the command computed now acts (d: command delay).

        The own state by the nominal model with the commands issued since its stamp,
        neighbours, field shifts and the reference by their rates. The neighbourhood's states
        and offsets are updated in place; returns the new own state, own offset and leader rows.
        """
        pred = self._pred
        if self._pred_last_k >= 0:              # the command issued at the previous tick
            pred.record(self._pred_last_k, self.out.log_u[self._pred_last_k])
        self._pred_last_k = k
        k_s = step_of(msgs["state"].sec, msgs["state"].nanosec, self.dt_ns)
        pred.observe_age(k - k_s)
        d = pred.cmd_delay()
        horizon = max(0, int(round(self.params["predictor.max_horizon"] / self.dt)))
        target = k + d

        def tau(msg) -> float:
            return min(target - step_of(msg.sec, msg.nanosec, self.dt_ns), horizon) * self.dt

        pred.observe(own, k_s, d)
        own = pred.predict(own, max(k_s, target - horizon), target, d)
        own_offset = extrapolate_rows(own_offset, tau(msgs["correction"]))
        nbh = self.nbh
        for j, name in enumerate(self.nb_names):
            msg = msgs[f"state:{name}"]
            if f"state:{name}" not in self.held_now:     # a lost link's neighbour stays put
                nbh.state[j] = extrapolate_state(nbh.state[j], nbh.accel[j], tau(msg))
            nbh.offset[j] = extrapolate_rows(nbh.offset[j], tau(msgs[f"correction:{name}"]))
        if self.pin > 0:
            leader = (extrapolate_rows(_rows(msgs["reference"]), tau(msgs["reference"]))
                      + extrapolate_rows(_rows(msgs["leader_shift"]), tau(msgs["leader_shift"])))
        return own, own_offset, leader


def _rows(msg: Joint) -> np.ndarray:
    """Return the rows ``[p, p', p'']`` (3, 2) of a reference or shift."""
    return np.stack([msg.position, msg.velocity, msg.effort])


def _sizes(name: str) -> tuple[int, int, int]:
    """Return the vector lengths of input ``name``: a state, or an xy value with its rates."""
    return STATE_SIZES if name.startswith("state") else XY_SIZES


def main(args=None) -> None:
    run_node(ControllerNode, args)


if __name__ == "__main__":
    main()
