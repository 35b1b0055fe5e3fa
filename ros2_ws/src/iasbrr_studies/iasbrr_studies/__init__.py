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
Studies across many runs: analysis, comparison, tuning, robustness, learning study.

Bag analysis and reports (`analysis`), the controller comparison of Table I (`compare`), gain
tuning (`tuning`), the robustness gate (`robustness`), the learning study (`learning_study`)
and the held-out validation of the gains on generated scenarios (`heldout`); `cases` holds the
tasks and gain sets they share, `engine` maps a study's runs over its cases.
"""
