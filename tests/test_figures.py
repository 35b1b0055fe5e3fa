"""The analysis and comparison figures read well (issue 14): no overlapping labels, no
redundant panels, y-limits that show the run rather than its start-up spike."""

import numpy as np
import pytest

from iasbrr_studies.analysis import plot_errors, plot_paths, plot_sliding, robust_limits
from iasbrr_bringup.inprocess import simulate
from iasbrr_bringup.scenario import load_scenario


@pytest.fixture(scope="module")
def runs():
    return {name: simulate(load_scenario(name, {"duration": 6.0}))
            for name in ("p2p", "p2p_obstacles")}


def _boxes(fig, artists):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    return [a.get_window_extent(renderer) for a in artists if a.get_text()]


def _overlaps(boxes) -> list[tuple[int, int]]:
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i].overlaps(boxes[j])]


def test_robust_limits_ignore_a_start_up_spike():
    t = np.linspace(0.0, 20.0, 2001)
    values = np.sin(t)[:, None] * 1e-3
    values[:5] = 0.2                                       # the spike at t = 0
    lo, hi = robust_limits(t, values)
    assert -1.3e-3 < lo < -0.9e-3 and 0.9e-3 < hi < 1.3e-3
    assert robust_limits(t, np.sin(t)[:, None]) is None     # nothing to hide


def test_errors_without_field_shift_is_one_panel(runs):
    assert len(plot_errors(runs["p2p"]).axes) == 1
    fig = plot_errors(runs["p2p_obstacles"])
    assert len(fig.axes) == 2
    assert not _overlaps(_boxes(fig, [ax.yaxis.label for ax in fig.axes]))
    for ax in fig.axes:                # the labels fit the figure
        box = _boxes(fig, [ax.yaxis.label])[0]
        assert box.y0 >= 0 and box.y1 <= fig.bbox.height


def test_sliding_surface_axes_are_not_flattened_by_the_spike(runs):
    res = runs["p2p"]
    fig = plot_sliding(res)
    s3 = fig.axes[0]
    lo, hi = s3.get_ylim()
    peak = np.abs(res.diag[:, :, 0, 6]).max()
    assert hi - lo < 0.2 * peak        # the spike is clipped, the run is visible
    assert any("clipped" in t.get_text() for t in s3.texts)


@pytest.mark.parametrize("name", ["p2p", "p2p_obstacles"])
def test_path_snapshot_labels_do_not_overlap(runs, name):
    fig = plot_paths(runs[name])
    ax = fig.axes[0]
    labels = [t for t in ax.texts if t.get_text().endswith(" s")]
    assert len(labels) >= 2
    assert not _overlaps(_boxes(fig, labels))


def test_comparison_error_panels_have_short_labels_that_do_not_collide(runs):
    from iasbrr_studies.compare import Run, plot_task
    res = runs["p2p_obstacles"]
    run = Run(task="p2p_obstacles", controller="orfbls_ihsmc", scenario=res.scenario,
              result=res, report={"fell": False}, compute_us=0.0)
    fig = plot_task([run, run], "test")
    labels = [ax.yaxis.label for ax in fig.axes]
    assert not _overlaps(_boxes(fig, labels))
