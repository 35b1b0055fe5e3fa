"""The analysis and comparison figures read well: no overlapping labels, no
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


def _saved_size_and_clipping(fig, dpi):
    """(width, height) in px at ``dpi`` and the artists outside the canvas (legends, labels)."""
    import io
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = canvas.get_width_height()
    outside = []
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    tight = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)   # to pixels
    for name, box in [("tight bbox", tight)] + [(f"legend {i}", leg.get_window_extent(renderer))
                                                for i, leg in enumerate(legends)]:
        if box.x0 < -1 or box.y0 < -1 or box.x1 > width + 1 or box.y1 > height + 1:
            outside.append((name, box.bounds))
    fig.savefig(io.BytesIO(), dpi=dpi)
    return (width, height), outside, len(legends)


def test_comparison_figure_is_a_readable_grid_with_one_legend(runs):
    """Figs. 5/6 of eleven controllers: at most four panels a row, fits 2400 px, no clipping."""
    from iasbrr_studies.cases import FIGURE_DPI
    from iasbrr_studies.compare import PANELS_PER_ROW, Run, plot_task
    res = runs["p2p_obstacles"]
    many = [Run(task="p2p_obstacles", controller=f"controller_{i}", scenario=res.scenario,
                result=res, report={"fell": False}, compute_us=0.0) for i in range(11)]
    fig = plot_task(many, "Fig. 6: p2p_obstacles")
    xy = [ax for ax in fig.axes if ax.get_xlabel() == "x [m]" or ax.get_title().startswith(
        "controller_")]
    lefts = sorted({round(ax.get_position().x0, 3) for ax in xy})
    assert len(lefts) <= PANELS_PER_ROW
    (width, _), outside, n_legends = _saved_size_and_clipping(fig, FIGURE_DPI)
    assert 1200 <= width <= 2400
    assert not outside, outside
    assert n_legends == 2                           # the paths' and the controllers'
    legends = [leg.get_window_extent() for leg in fig.legends]
    panels = [ax.get_window_extent() for ax in fig.axes]
    assert not any(leg.overlaps(panel) for leg in legends for panel in panels)
    assert not _overlaps(_boxes(fig, [ax.title for ax in xy]))


@pytest.mark.parametrize("name", ["plot_paths", "plot_tilt", "plot_commands", "plot_sliding",
                                  "plot_errors", "plot_estimation"])
def test_report_figures_fit_and_keep_their_legends(runs, name):
    from iasbrr_studies import analysis
    fig = getattr(analysis, name)(runs["p2p_obstacles"])
    (width, _), outside, _ = _saved_size_and_clipping(fig, 150)
    assert width <= 2400
    assert not outside, outside


def test_learning_heatmaps_fit(tmp_path):
    """The learning study's heatmaps from a small synthetic grid: sizes at the saved dpi."""
    import matplotlib.image as mpimg
    from iasbrr_studies.learning_study import plot_heatmaps
    rows = []
    for task in ("p2p", "line"):
        for unc in ("shipped", "all"):
            for rate in (1.0, 1000.0):
                for k5 in (1.0, 0.001):
                    for setup, ctrl in (("learning", "orfbls_ihsmc"), ("learning", "ihsmc")):
                        rows.append({"task": task, "controller": ctrl, "setup": setup,
                                     "rate_scale": rate, "k5_scale": k5, "uncertainty": unc,
                                     "ITAE": 1.0 + rate / 1000, "chattering": 2.0, "r2": 0.5,
                                     "nrmse": 0.1, "fell": False})
    for path in plot_heatmaps(rows, tmp_path):
        height, width = mpimg.imread(path).shape[:2]
        assert width <= 2400 and height <= 2400
