"""Tests of the communication-graph convention and validation (paper Sec. II-B)."""

import numpy as np
import pytest

from formation_leader.graph import (
    CommunicationGraph,
    GraphError,
    chain,
    ring_with_pin,
    tree,
)

NAMES3 = ("robot_1", "robot_2", "robot_3")


def two_pins():
    """leader -> robot_1, leader -> robot_2, robot_1 -> robot_3, robot_2 -> robot_3."""
    return CommunicationGraph.from_edges(
        NAMES3, [("robot_1", "robot_3"), ("robot_2", "robot_3")], ["robot_1", "robot_2"]
    )


ALL_GRAPHS = {
    "tree": lambda: tree(NAMES3),
    "chain": lambda: chain(NAMES3),
    "ring_with_pin": lambda: ring_with_pin(NAMES3),
    "two_pins": two_pins,
}


def test_convention_receiver_row():
    g = CommunicationGraph.from_edges(["robot_1", "robot_2"], [("robot_1", "robot_2")],
                                      ["robot_1"])
    # robot_2 (index 1) receives from robot_1 (index 0)
    assert g.A[1, 0] == 1.0 and g.A[0, 1] == 0.0
    assert g.in_neighbours(1) == (0,)
    assert g.in_neighbours(0) == ()
    np.testing.assert_array_equal(np.diag(g.D), g.A.sum(axis=1))
    np.testing.assert_array_equal(g.L, [[0.0, 0.0], [-1.0, 1.0]])


@pytest.mark.parametrize("make", ALL_GRAPHS.values(), ids=ALL_GRAPHS.keys())
def test_laplacian_rows_sum_to_zero(make):
    g = make()
    np.testing.assert_allclose(g.L.sum(axis=1), 0.0, atol=0.0)
    np.testing.assert_array_equal(g.S, g.L + np.diag(g.b))


def test_weights_from_edges():
    g = CommunicationGraph.from_edges(
        NAMES3, [("robot_1", "robot_2", 2.5), ("robot_2", "robot_3")], {"robot_1": 0.5}
    )
    assert g.A[1, 0] == 2.5 and g.A[2, 1] == 1.0
    idx, w = g.neighbour_weights(1)
    assert idx == (0,) and w.tolist() == [2.5]
    assert g.pin_weight(0) == 0.5 and g.pin_weight(1) == 0.0
    assert g.pinned(0) and not g.pinned(2)
    assert g.index("robot_3") == 2


def test_tree_matrices():
    g = tree(NAMES3)
    np.testing.assert_array_equal(g.S, [[1, 0, 0], [-1, 1, 0], [-1, 0, 1]])
    np.testing.assert_allclose(g.q, [1.0, 2.0, 2.0], rtol=1e-15)
    np.testing.assert_allclose(np.diag(g.Lambda), [1.0, 0.5, 0.5], rtol=1e-15)
    # eig Q = 0.63, 1, 2.37 (= 3/2 -+ sqrt(3)/2 and 1)
    np.testing.assert_allclose(
        np.linalg.eigvalsh(g.Q), [1.5 - np.sqrt(3) / 2, 1.0, 1.5 + np.sqrt(3) / 2], rtol=1e-12
    )


def test_chain_q():
    g = chain(NAMES3)
    np.testing.assert_allclose(g.q, [1.0, 2.0, 3.0], rtol=1e-15)
    assert g.in_neighbours(2) == (1,)


@pytest.mark.parametrize(
    "make, expected",
    [(ALL_GRAPHS["tree"], 0.634), (ALL_GRAPHS["chain"], 0.410),
     (ALL_GRAPHS["ring_with_pin"], 0.103), (two_pins, 1.333)],
    ids=["tree", "chain", "ring_with_pin", "two_pins"],
)
def test_lyapunov_margin_positive(make, expected):
    g = make()
    Q = g.Q
    np.testing.assert_allclose(Q, Q.T, atol=0.0)
    assert g.lyapunov_margin() == pytest.approx(expected, abs=1e-3)
    assert g.lyapunov_margin("general") > 0.0


def test_paper_certificate_fails_for_large_star_but_graph_is_valid():
    """Lambda = diag(1/q) is not a certificate for every spanning-tree graph."""
    names = [f"robot_{k}" for k in range(10)]
    g = tree(names)  # accepted: S is a nonsingular M-matrix
    assert g.lyapunov_margin("paper") < 0.0
    assert g.lyapunov_margin("general") > 0.0


def test_graph_is_immutable_and_comparable():
    g = tree(NAMES3)
    with pytest.raises(ValueError):
        g.A[0, 1] = 1.0
    assert g == tree(NAMES3) and hash(g) == hash(tree(NAMES3))
    assert g != chain(NAMES3)


@pytest.mark.parametrize(
    "names, edges, pinned, match",
    [
        (NAMES3, [("robot_1", "robot_2")], ["robot_1"],
         "without a directed path from the leader: robot_3"),
        (NAMES3, [("robot_1", "robot_1")], ["robot_1"], "self-loop on robot_1"),
        (("robot_1", "robot_1"), [], ["robot_1"], "duplicate robot names: robot_1"),
        (NAMES3, [("robot_1", "robot_9")], ["robot_1"], "unknown robot 'robot_9'"),
        (NAMES3, [], ["robot_9"], "pinned: unknown robot 'robot_9'"),
        (NAMES3, [], "robot_1", "pinned: expected a mapping or a list"),
        (NAMES3, [("robot_1", "robot_2", -1.0)], ["robot_1"],
         "robot_1 -> robot_2: weight must be finite and > 0"),
        (NAMES3, [("robot_1", "robot_2", 0.0)], ["robot_1"], "robot_1 -> robot_2: weight"),
        (NAMES3, [("robot_1", "robot_2"), ("robot_1", "robot_2")], ["robot_1"], "duplicate edge"),
        (NAMES3, [("robot_1", "robot_2"), ("robot_1", "robot_3")], [], "no robot is pinned"),
        (NAMES3, [("robot_1", "robot_2")], {"robot_1": -2.0}, "pinned robot_1: weight"),
        # ring without a pin: nobody hears the leader
        (NAMES3, [("robot_1", "robot_2"), ("robot_2", "robot_3"), ("robot_3", "robot_1")], [],
         "without a directed path from the leader: robot_1, robot_2, robot_3"),
        # robot_4 only sends to robot_3; neither hears the leader
        (NAMES3 + ("robot_4",), [("robot_1", "robot_2"), ("robot_4", "robot_3")], ["robot_1"],
         "without a directed path from the leader: robot_3, robot_4"),
    ],
)
def test_refusals_from_edges(names, edges, pinned, match):
    with pytest.raises(GraphError, match=match):
        CommunicationGraph.from_edges(names, edges, pinned)


@pytest.mark.parametrize(
    "A, b, match",
    [
        (np.zeros((2, 3)), np.ones(2), "square"),
        ([[0.0, 0.0], [-1.0, 0.0]], [1.0, 0.0], r"negative weight A\[1, 0\]"),
        ([[1.0, 0.0], [1.0, 0.0]], [1.0, 0.0], "self-loops are not allowed: robot_1"),
        ([[0.0, 0.0], [np.nan, 0.0]], [1.0, 0.0], "non-finite"),
        ([[0.0, 0.0], [1.0, 0.0]], [1.0, -1.0], "negative pinning weight for robots: robot_2"),
    ],
)
def test_refusals_constructor(A, b, match):
    with pytest.raises(GraphError, match=match):
        CommunicationGraph(("robot_1", "robot_2"), A, b)


def test_graph_error_is_value_error():
    assert issubclass(GraphError, ValueError)
