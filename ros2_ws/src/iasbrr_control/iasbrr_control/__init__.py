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
The controllers: ORFBLs learning system, IHSMC formation law, their baselines, one ROS node.

A ROS-free core (``bundles`` the kernels' named arguments, ``ihsmc`` and ``bsmc`` the laws,
``orfbls``, ``bls`` and ``learners`` the estimators, ``lean`` the lean reference and neighbour
accelerations, ``laws`` the controller names and the per-robot dispatch, ``team`` the team's
control step, ``uncertainty`` the learner's ground truth, ``predictor`` the realtime delay
compensation) and ``controller_node``, which wires one robot's law to its topics.

Equations of the paper and where each is implemented (once, tagged ``# eq. (N)`` there;
docs/design.md, "Equations -> code", says where the code departs from the paper):

=========  ==============================================  =====================================
eq.        what                                            code
=========  ==============================================  =====================================
(1)        nominal planar model: b_theta, g_theta, b_x,    ``iasbrr_sim.model.planar_bg``
           g_x
(3)-(9)    ORFBLs forward pass                             ``orfbls.orfbls_output_ws``
(14)-(15)  tilt errors e1, e2 (theta* = 0 or the lean      ``ihsmc.ihsmc_robot``
           reference)
(18)-(19)  formation errors e3, e4 of robot i, leader as   ``ihsmc.formation_errors``
           node 0
(20)-(21)  stacked e3 = S (x - x*), e4 = S (v - v*)        ``ihsmc.ihsmc_team_centralised``
(23)       known part of e4' (consistent form), row i      ``ihsmc.formation_errors``
(24)-(26)  sliding surfaces S1, S2, S3, gain-sign policy   ``ihsmc._surfaces``
(29)-(31)  u = Gamma^-1 [...], the stacked solve           ``ihsmc.ihsmc_team_centralised``
(29)-(31)  row i with the scalar Gamma_i (distributed,     ``ihsmc.ihsmc_robot``
           ours)
(30)       reaching term k4 S + k5 tanh(S / w), both laws  ``ihsmc.reaching_law``
(33)       V = 1/2 S3^T S3 (its sliding part)              ``laws.lyapunov``
(35)       gradient adaptation of every estimator          ``orfbls.adapt``
(39)-(41)  repulsive potentials and their shifts           ``obstacle_field.potential``
                                                           ``._add_pair_shift``
(42)       shifted reference P_d + u_co                    ``iasbrr_bringup.inprocess._run_chunk``
=========  ==============================================  =====================================
"""
