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
Directed communication graph of the follower robots (paper Sec. II-B).

This module is THE place where the graph convention of the project is
defined; every other module must obtain A, L, B and S from here.

Convention
----------
* Robots (followers) are indexed ``0 .. n-1`` and have unique names.
* ``a_ij > 0`` iff follower ``i`` RECEIVES from follower ``j``: robot i's
  controller subscribes to robot j's state.  Row ``i`` of ``A`` therefore
  lists the robots that ``i`` listens to.
* ``d_i = sum_j a_ij`` (row sums = in-degree), ``D = diag(d_i)``,
  ``L = D - A``; the rows of ``L`` sum to zero.
* ``B = diag(b_i)`` with ``b_i > 0`` iff robot ``i`` receives the virtual
  leader's reference ("pinned"); ``b_i`` is the paper's ``a_i(n+1)``.
* ``S = L + B`` is the paper's ``S_G`` used in the consensus errors (20)-(21):
  ``e_3 = S (x - x*)``.

Public code mixes this convention with its transpose (column sums from a
MATLAB ``digraph`` adjacency); for a directed graph that silently transposes
``L``.  Do not build ``L`` anywhere else.

Lyapunov certificate
--------------------
The paper (after Assumption 1) defines a diagonal matrix -- also called ``A``
there, a symbol clash with the adjacency matrix; it is called ``Lambda`` here
-- by ``[1/a_1 ... 1/a_n]^T = S^{-1} 1`` and states ``Lambda S + S^T Lambda = Q``
is positive definite.  Two remarks:

* The paper's claim "L-bar is symmetric" is false for a directed graph and is
  not needed: with the leader as the root of a spanning tree, ``S`` is a
  nonsingular M-matrix, so ``q = S^{-1} 1 > 0``.
* ``Lambda = diag(1/q_i)`` does NOT make ``Q`` positive definite for every such
  graph.  Counter-example: the star ``leader -> robot_0 -> robot_k``
  (``k = 1..n-1``) gives ``lambda_min(Q) = 0`` for ``n = 9`` and ``< 0`` for
  ``n >= 10`` (e.g. ``-0.081`` for ``n = 10``).  A diagonal certificate that
  always exists for a nonsingular M-matrix is ``P = diag(w_i / q_i)`` with
  ``w = S^{-T} 1`` (then ``diag(q) (P S + S^T P) diag(q)`` is a symmetric
  Z-matrix with positive row sums).  :meth:`CommunicationGraph.validate`
  therefore requires the general certificate, and
  :meth:`CommunicationGraph.lyapunov_margin` reports either one.  The paper's
  Lyapunov proof (33)-(37) does not use ``Q`` at all.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

#: Condition number of ``S`` above which it is treated as singular.
MAX_CONDITION = 1.0e12


class GraphError(ValueError):
    """An invalid communication graph (message names the robots/edge)."""


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _checked_names(names: Iterable[str]) -> tuple[str, ...]:
    names = tuple(names)
    for name in names:
        if not isinstance(name, str) or not name:
            raise GraphError(f"robot names must be non-empty strings, got {name!r}")
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise GraphError(f"duplicate robot names: {', '.join(duplicates)}")
    return names


def _names_of(names: Iterable[str], indices: Iterable[int]) -> str:
    names = tuple(names)
    return ", ".join(names[i] for i in indices)


@dataclass(frozen=True, eq=False)
class CommunicationGraph:
    """
    Weighted directed graph of ``n`` followers plus the virtual leader.

    Parameters
    ----------
    names : tuple of str
        Robot names; index ``i`` of every matrix refers to ``names[i]``.
    A : numpy.ndarray, shape (n, n)
        Adjacency matrix, ``A[i, j] > 0`` iff robot i receives from robot j
        (dimensionless weights).  Stored as a read-only float64 copy.
    b : numpy.ndarray, shape (n,)
        Pinning weights, ``b[i] > 0`` iff robot i receives the virtual
        leader's reference.  Stored as a read-only float64 copy.

    Raises
    ------
    GraphError
        On malformed input, self-loops, duplicate names, robots without a
        directed path from the leader, singular ``S`` or a failing Lyapunov
        certificate (see :meth:`validate`).

    Notes
    -----
    Instances are immutable; ``==`` compares names and weights exactly.

    """

    names: tuple[str, ...]
    A: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        names = _checked_names(self.names)
        n = len(names)
        if n == 0:
            raise GraphError("a communication graph needs at least one robot")
        A = np.array(self.A, dtype=np.float64)
        b = np.array(self.b, dtype=np.float64)
        if A.shape != (n, n):
            raise GraphError(f"A must be square with shape ({n}, {n}) for {n} names, "
                             f"got {A.shape}")
        if b.shape != (n,):
            raise GraphError(f"b must have shape ({n},), got {b.shape}")
        for label, array in (("A", A), ("b", b)):
            if not np.all(np.isfinite(array)):
                raise GraphError(f"{label} contains non-finite entries")
        bad = np.argwhere(A < 0.0)
        if bad.size:
            i, j = bad[0]
            raise GraphError(
                f"negative weight A[{i}, {j}] = {A[i, j]} ({names[i]} receives from {names[j]})"
            )
        bad_pins = np.flatnonzero(b < 0.0)
        if bad_pins.size:
            raise GraphError(f"negative pinning weight for robots: {_names_of(names, bad_pins)}")
        loops = np.flatnonzero(np.diag(A) != 0.0)
        if loops.size:
            raise GraphError(f"self-loops are not allowed: {_names_of(names, loops)}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "A", _readonly(A))
        object.__setattr__(self, "b", _readonly(b))
        self.validate()

    # ------------------------------------------------------------------ build
    @classmethod
    def from_edges(
        cls,
        names: Iterable[str],
        edges: Iterable[tuple],
        pinned: Mapping[str, float] | Iterable[str],
    ) -> CommunicationGraph:
        """
        Build a graph from named edges.

        Parameters
        ----------
        names : iterable of str
            Robot names, in index order.
        edges : iterable of tuple
            ``(source, target)`` or ``(source, target, weight)``: ``target``
            receives from ``source``, i.e. ``A[target, source] = weight``
            (default 1.0, must be > 0).
        pinned : mapping str -> float or iterable of str
            Robots that receive the virtual leader, with weight ``b_i > 0``
            (weight 1.0 for a plain iterable of names).

        Returns
        -------
        CommunicationGraph

        Raises
        ------
        GraphError
            Unknown names, duplicate edges, self-loops, non-positive or
            non-finite weights (message names the edge/robot), plus every
            check of the constructor.

        """
        names = _checked_names(names)
        index = {name: i for i, name in enumerate(names)}
        n = len(names)
        A = np.zeros((n, n))
        seen_edges: set[tuple[str, str]] = set()
        for edge in edges:
            edge = tuple(edge)
            if len(edge) not in (2, 3):
                raise GraphError(f"edge {edge!r}: expected (source, target) or "
                                 "(source, target, weight)")
            source, target = edge[0], edge[1]
            label = f"edge {source} -> {target}"
            try:
                weight = float(edge[2]) if len(edge) == 3 else 1.0
            except (TypeError, ValueError, OverflowError):    # 10**400 has no float
                raise GraphError(f"{label}: weight must be a number, got {edge[2]!r}") from None
            for endpoint in (source, target):
                if endpoint not in index:
                    raise GraphError(f"{label}: unknown robot {endpoint!r}")
            if source == target:
                raise GraphError(f"{label}: self-loop on {source}")
            if (source, target) in seen_edges:
                raise GraphError(f"{label}: duplicate edge")
            if not np.isfinite(weight) or weight <= 0.0:
                raise GraphError(f"{label}: weight must be finite and > 0, got {weight}")
            seen_edges.add((source, target))
            A[index[target], index[source]] = weight
        if isinstance(pinned, str):
            raise GraphError(f"pinned: expected a mapping or a list of robot names, "
                             f"got {pinned!r}")
        b = np.zeros(n)
        items = pinned.items() if isinstance(pinned, Mapping) else ((name, 1.0) for name in pinned)
        for name, weight in items:
            if name not in index:
                raise GraphError(f"pinned: unknown robot {name!r}")
            try:
                weight = float(weight)
            except (TypeError, ValueError, OverflowError):    # 10**400 has no float
                raise GraphError(
                    f"pinned {name}: weight must be a number, got {weight!r}") from None
            if not np.isfinite(weight) or weight <= 0.0:
                raise GraphError(f"pinned {name}: weight must be finite and > 0, got {weight}")
            b[index[name]] = weight
        return cls(names, A, b)

    # ------------------------------------------------------------ matrices
    @property
    def n(self) -> int:
        """Number of follower robots."""
        return len(self.names)

    @property
    def D(self) -> np.ndarray:
        """In-degree matrix ``diag(sum_j a_ij)``, shape (n, n)."""
        return np.diag(self.A.sum(axis=1))

    @property
    def L(self) -> np.ndarray:
        """Laplacian ``L = D - A`` (rows sum to zero), shape (n, n)."""
        return self.D - self.A

    @property
    def B(self) -> np.ndarray:
        """Pinning matrix ``diag(b_i)``, shape (n, n)."""
        return np.diag(self.b)

    @property
    def S(self) -> np.ndarray:
        """``S = L + B``, the paper's ``S_G`` in (20)-(23), shape (n, n)."""
        return self.L + self.B

    @property
    def q(self) -> np.ndarray:
        """
        ``q = S^{-1} 1`` (positive for a valid graph), shape (n,).

        The paper writes ``[1/a_1 ... 1/a_n]^T = S^{-1} 1`` (Sec. II-B).
        """
        return np.linalg.solve(self.S, np.ones(self.n))

    @property
    def Lambda(self) -> np.ndarray:
        """Paper's diagonal Lyapunov weight ``diag(1/q_i)`` (called ``A`` there)."""
        return np.diag(1.0 / self.q)

    @property
    def Q(self) -> np.ndarray:
        """Paper's ``Q = Lambda S + S^T Lambda`` (symmetric), shape (n, n)."""
        return self.lyapunov_certificate("paper")[1]

    def lyapunov_certificate(self, kind: str = "paper") -> tuple[np.ndarray, np.ndarray]:
        """
        Diagonal Lyapunov weight ``P`` and ``Q = P S + S^T P``.

        Parameters
        ----------
        kind : {"paper", "general"}
            ``"paper"``: ``P = Lambda = diag(1/q_i)`` (Sec. II-B; not always
            positive definite, see module docstring).  ``"general"``:
            ``P = diag(w_i / q_i)``, ``w = S^{-T} 1``, positive definite for
            every nonsingular M-matrix ``S``.

        Returns
        -------
        P, Q : numpy.ndarray, shape (n, n)

        """
        S = self.S
        q = np.linalg.solve(S, np.ones(self.n))
        if kind == "paper":
            p = 1.0 / q
        elif kind == "general":
            p = np.linalg.solve(S.T, np.ones(self.n)) / q
        else:
            raise ValueError(f"kind: unknown certificate {kind!r} (allowed: 'paper', 'general')")
        P = np.diag(p)
        return P, P @ S + S.T @ P

    def lyapunov_margin(self, kind: str = "paper") -> float:
        """
        Smallest eigenvalue of ``Q`` for the certificate ``kind``.

        Positive iff the certificate proves ``P S + S^T P > 0``.  See
        :meth:`lyapunov_certificate` for ``kind``.
        """
        return float(np.linalg.eigvalsh(self.lyapunov_certificate(kind)[1])[0])

    # ------------------------------------------------------------ queries
    def index(self, name: str) -> int:
        """Index of robot ``name``; :class:`GraphError` if unknown."""
        try:
            return self.names.index(name)
        except ValueError:
            raise GraphError(f"unknown robot {name!r}") from None

    def in_neighbours(self, i: int) -> tuple[int, ...]:
        """Sorted indices ``j`` with ``a_ij > 0`` (robots that ``i`` receives from)."""
        return tuple(int(j) for j in np.flatnonzero(self.A[i] > 0.0))

    def neighbour_weights(self, i: int) -> tuple[tuple[int, ...], np.ndarray]:
        """
        In-neighbours of robot ``i`` and their weights ``a_ij``.

        Returns
        -------
        indices : tuple of int
            As :meth:`in_neighbours`.
        weights : numpy.ndarray, shape (len(indices),)
            ``A[i, indices]``.

        """
        indices = self.in_neighbours(i)
        return indices, self.A[i, list(indices)].copy()

    def pin_weight(self, i: int) -> float:
        """Weight ``b_i`` with which robot ``i`` receives the leader (0 if not pinned)."""
        return float(self.b[i])

    def pinned(self, i: int) -> bool:
        """Return True iff robot ``i`` receives the virtual leader's reference."""
        return bool(self.b[i] > 0.0)

    def reachable_from_leader(self) -> np.ndarray:
        """
        Boolean mask, shape (n,): robots with a directed path from the leader.

        Information flows leader -> pinned robots and ``j -> i`` whenever
        ``a_ij > 0``.
        """
        reached = self.b > 0.0
        frontier = list(np.flatnonzero(reached))
        while frontier:
            j = frontier.pop()
            for i in np.flatnonzero((self.A[:, j] > 0.0) & ~reached):
                reached[i] = True
                frontier.append(i)
        return reached

    def validate(self) -> None:
        """
        Check Assumption 1 and its consequences (called by the constructor).

        Raises
        ------
        GraphError
            If some robot has no directed path from the leader (message lists
            them), if ``S`` is numerically singular (``cond(S) > MAX_CONDITION``)
            or if the general diagonal Lyapunov certificate fails numerically.

        """
        unreachable = np.flatnonzero(~self.reachable_from_leader())
        if unreachable.size:
            hint = "" if np.any(self.b > 0.0) else " (no robot is pinned to the leader)"
            raise GraphError(
                "robots without a directed path from the leader: "
                f"{_names_of(self.names, unreachable)}{hint}"
            )
        cond = np.linalg.cond(self.S)
        if not np.isfinite(cond) or cond > MAX_CONDITION:
            raise GraphError(f"S = L + B is singular (cond = {cond:.3g})")
        margin = self.lyapunov_margin("general")
        if not margin > 0.0:
            raise GraphError(f"no diagonal Lyapunov certificate: lambda_min(Q) = {margin:.3g}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CommunicationGraph):
            return NotImplemented
        return (
            self.names == other.names
            and np.array_equal(self.A, other.A)
            and np.array_equal(self.b, other.b)
        )

    def __hash__(self) -> int:
        return hash((self.names, self.A.tobytes(), self.b.tobytes()))


# ------------------------------------------------------------------ factories
def tree(names: Iterable[str]) -> CommunicationGraph:
    """
    Leader -> ``names[0]``, ``names[0]`` -> every other robot.

    This is the project's default for the paper's Fig. 3, whose topology is
    not specified in the text (a choice, not the paper's).  With three robots
    ``S = [[1,0,0],[-1,1,0],[-1,0,1]]`` and ``q = [1, 2, 2]``.
    """
    names = tuple(names)
    return CommunicationGraph.from_edges(names, [(names[0], other) for other in names[1:]],
                                         [names[0]])


def chain(names: Iterable[str]) -> CommunicationGraph:
    """Leader -> ``names[0]`` -> ``names[1]`` -> ... -> ``names[-1]``."""
    names = tuple(names)
    return CommunicationGraph.from_edges(names, zip(names[:-1], names[1:]), [names[0]])


def ring_with_pin(names: Iterable[str]) -> CommunicationGraph:
    """
    Directed ring ``names[k] -> names[k+1]`` (cyclic) with ``names[0]`` pinned.

    Needs at least two robots.
    """
    names = tuple(names)
    if len(names) < 2:
        raise GraphError("a ring needs at least two robots")
    return CommunicationGraph.from_edges(names, zip(names, names[1:] + names[:1]), [names[0]])
