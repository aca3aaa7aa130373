"""The report's figures drawn for less (report/style.py) still show what they showed: minor
ticks drawn as marker lines are matplotlib's own to the pixel, a min/max envelope keeps every
pixel column's extremes, and the fixed margins of an earthquake run's figures leave no label
over another axes or outside the figure."""

from __future__ import annotations

import numpy as np
import pytest
from test_report import synthetic_iterate

from shaketest.report import style
from shaketest.report.build import DEFAULT_TOLERANCE, load_runs
from shaketest.report.sections import analyse, run_plots


def _raster(fig) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def _log_figure(margins):
    """Log-log and semi-log panels sharing their x-axis, a log y spanning eight decades."""
    fig, axes = style.new_figure(2, 2, "minor ticks", margins=margins, sharex=True)
    f = np.geomspace(0.3, 40.0, 300)
    axes[0, 0].loglog(f, 1e-11 * f ** 5)
    axes[1, 0].semilogx(f, np.sin(f))
    axes[0, 1].loglog(f, f)
    axes[1, 1].semilogx(f, np.cos(f))
    axes[1, 1].set_xlim(0.5, 30.0)
    style.tidy_log_axes(fig)
    return fig


@pytest.mark.parametrize("margins", [None, style.GRID_LABELLED], ids=["constrained", "fixed"])
def test_marked_minor_ticks_are_matplotlibs_own_to_the_pixel(margins):
    own = _log_figure(margins)
    n_minor = sum(len(ax.xaxis.get_minorticklocs()) + len(ax.yaxis.get_minorticklocs())
                  for ax in own.axes)
    marked = _log_figure(margins)
    style.marked_minor_ticks(marked)
    assert n_minor > 100  # there were minor ticks to draw
    assert all(len(ax.xaxis.get_minorticklocs()) == len(ax.yaxis.get_minorticklocs()) == 0
               for ax in marked.axes)  # matplotlib makes none of its own any more
    a, b = _raster(own), _raster(marked)
    assert a.shape == b.shape and np.array_equal(a, b)


def test_envelope_keeps_every_pixel_columns_extremes():
    rng = np.random.default_rng(3)
    fs, n = 1000.0, 60_204  # an El Centro pass: 60 s at 1 kHz
    y = np.cumsum(rng.standard_normal(n)) * 1e-3 + 0.01 * rng.standard_normal(n)
    y[rng.integers(0, n, 40)] += rng.choice([-1.0, 1.0], 40) * 0.5  # one-sample spikes
    t = np.arange(n) / fs
    te, ye = style.envelope(t, y)
    assert ye.size <= 2 * style.ENVELOPE_BUCKETS and np.all(np.diff(te) >= 0)
    assert set(np.round(te * fs).astype(int)) <= set(range(n))  # real samples only
    assert np.array_equal(ye, y[np.round(te * fs).astype(int)])
    fig, axes = style.new_figure(3, 1, "envelope", margins=style.STACKED_TITLED, sharex=True)
    ax = axes[0, 0]
    ax.plot(te, ye)
    ax.set_xlim(t[0], t[-1])
    _raster(fig)
    def column(x):
        return np.floor(ax.transData.transform(np.column_stack([x, np.zeros_like(x)]))[:, 0])

    cols, cols_e = column(t).astype(int), column(te).astype(int)
    first = cols.min()
    top = np.full(cols.max() - first + 1, -np.inf)
    bottom = np.full_like(top, np.inf)
    np.maximum.at(top, cols - first, y)
    np.minimum.at(bottom, cols - first, y)
    top_e, bottom_e = np.full_like(top, -np.inf), np.full_like(top, np.inf)
    np.maximum.at(top_e, cols_e - first, ye)
    np.minimum.at(bottom_e, cols_e - first, ye)
    # a bucket is narrower than a column, so each column's extreme is drawn in it or beside it
    near_top = np.maximum(top_e, np.maximum(np.roll(top_e, 1), np.roll(top_e, -1)))
    near_bottom = np.minimum(bottom_e, np.minimum(np.roll(bottom_e, 1), np.roll(bottom_e, -1)))
    assert np.all(near_top >= top) and np.all(near_bottom <= bottom)
    assert np.all(top_e <= top) and np.all(bottom_e >= bottom)  # and nothing drawn is made up
    assert ye.max() == y.max() and ye.min() == y.min()


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_fixed_layout_keeps_every_label_on_the_figure_and_off_the_other_axes(tmp_path):
    synthetic_iterate(tmp_path / "run.h5")
    run = load_runs([tmp_path / "run.h5"])[0]
    plots = run_plots(analyse(run, DEFAULT_TOLERANCE), "01-iterate", DEFAULT_TOLERANCE)()
    fixed = [p for p in plots if p.fig.get_layout_engine() is None]
    assert len(fixed) == 6  # every figure of an earthquake run
    for plot in fixed:
        fig = plot.fig
        style.png_bytes(fig)
        renderer = fig.canvas.get_renderer()
        page = fig.bbox
        floor = style.CAPTION_INCHES * fig.dpi  # the caption's margin stays free
        decorated = [ax.get_tightbbox(renderer) for ax in fig.axes]
        title = fig._suptitle.get_window_extent(renderer)
        for k, box in enumerate(decorated):
            assert box.x0 >= page.x0 and box.x1 <= page.x1 and box.y1 <= page.y1, plot.slug
            assert box.y0 >= floor, plot.slug
            assert not _overlaps(title, box), plot.slug
            for j, other in enumerate(fig.axes):
                if j != k:
                    assert not _overlaps(box, other.get_window_extent(renderer)), \
                        (plot.slug, k, j)
