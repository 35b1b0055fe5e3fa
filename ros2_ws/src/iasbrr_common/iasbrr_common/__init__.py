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
What every IASBRR node shares: wire contract, node runtime, input limits, command line.

The wire contract (topic names and layouts of the standard messages, QoS, frames, lockstep
stamps, the wiring table), the node runtime (the node base class, scheduling, holdover, faults),
input limits and command-line plumbing.
"""
