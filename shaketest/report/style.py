"""Shared look of the report's figures: sizes, colours, unit conversions at the user's edge.

Figures are plain :class:`matplotlib.figure.Figure` objects (no pyplot state), laid out with
matplotlib's constrained layout, or, where the figure's decorations are known in advance (an
earthquake run's figures), with fixed margins (:class:`Margins`): constrained layout measures
every tick label twice before the figure is drawn, which costs more than drawing it. The
bottom :data:`CAPTION_INCHES` of every figure are left free: the PNG is cropped to its content
(``bbox_inches="tight"``) and the PDF page gets the caption written there.

Drawing costs most where matplotlib makes many objects: an unlabelled minor tick is drawn as
one marker line per axis (:func:`marked_minor_ticks`), and a long trace as its min/max envelope
at the PNG's pixel width (:func:`envelope`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..signals.units import G

#: figure size, inches (width, height), and PNG resolution
FIGSIZE = (10.0, 6.6)
DPI = 100
#: buckets of a min/max-decimated trace (:func:`envelope`): the PNG's width in pixels, so a
#: bucket is never wider than a pixel column of the axes
ENVELOPE_BUCKETS = int(FIGSIZE[0] * DPI)
#: height kept free at the bottom of every figure for the PDF caption, inches
CAPTION_INCHES = 0.62
#: colours: reference, achieved, ideal, tolerance band, out-of-tolerance
REFERENCE = "black"
ACHIEVED = "tab:red"
IDEAL = "0.35"
BAND = "tab:green"
OUTSIDE = "tab:red"
#: colours of the runs in comparison figures
RUN_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown")


@dataclass
class Plot:
    """One figure of the report.

    Parameters
    ----------
    slug : str
        File-name stem of the PNG (``"01-iterate-time-histories"``).
    caption : str
        One or two sentences saying what is shown, with the paper figure it corresponds to.
    fig : matplotlib.figure.Figure
    """

    slug: str
    caption: str
    fig: object


@dataclass(frozen=True)
class Margins:
    """A fixed layout: the room, in inches, the axes leave for their decorations.

    ``left`` holds the first column's y tick labels and y label, ``wgap`` the same of every
    further column; ``bottom`` (above the caption's :data:`CAPTION_INCHES`) the bottom row's x
    tick labels and x label, ``hgap`` what stands between two rows (nothing but a little air
    where the rows share their x-axis and only the bottom one is labelled); ``top`` the bold
    suptitle, and the top row's axes titles where it has them.
    """

    top: float
    hgap: float
    left: float = 0.85
    right: float = 0.15
    bottom: float = 0.5
    wgap: float = 0.95

    def gridspec(self, nrows: int, ncols: int, height: float) -> dict:
        r"""The ``gridspec_kw`` placing ``nrows`` × ``ncols`` axes on a figure
        :data:`FIGSIZE`\ [0] wide and ``height`` tall (fractions of the figure; the gaps as
        fractions of the mean axes width and height, as :class:`~matplotlib.gridspec.GridSpec`
        takes them)."""
        width = FIGSIZE[0]
        left, right = self.left / width, 1.0 - self.right / width
        bottom, top = (CAPTION_INCHES + self.bottom) / height, 1.0 - self.top / height
        ax_w = ((right - left) * width - (ncols - 1) * self.wgap) / ncols
        ax_h = ((top - bottom) * height - (nrows - 1) * self.hgap) / nrows
        return {"left": left, "right": right, "bottom": bottom, "top": top,
                "wspace": self.wgap / ax_w, "hspace": self.hgap / ax_h}


#: stacked panels sharing their x-axis, labelled on the bottom one; the top panel titled
STACKED_TITLED = Margins(top=0.66, hgap=0.12)
#: a grid whose every panel has its x tick labels and x label (no axes titles)
GRID_LABELLED = Margins(top=0.45, hgap=0.58, left=0.75, wgap=0.8)
#: a grid of titled top panels over bottom panels, each with its own x tick labels, the
#: bottom ones with their x label
GRID_TITLED = Margins(top=0.66, hgap=0.36)


def new_figure(nrows: int = 1, ncols: int = 1, title: str = "", height: float | None = None,
               margins: Margins | None = None, **subplot_kw):
    """A figure with a bold suptitle and room for the caption, laid out by constrained
    layout or, given ``margins``, at fixed positions.

    Returns
    -------
    (Figure, ndarray of Axes)
        Axes always as a 2-D array ``(nrows, ncols)``.
    """
    from matplotlib.figure import Figure

    h = height or FIGSIZE[1]
    if margins is None:
        fig = Figure(figsize=(FIGSIZE[0], h), layout="constrained")
        c = CAPTION_INCHES / h
        fig.get_layout_engine().set(rect=(0.0, c, 1.0, 1.0 - c), h_pad=0.06, w_pad=0.06)
    else:
        fig = Figure(figsize=(FIGSIZE[0], h))
        subplot_kw["gridspec_kw"] = dict(subplot_kw.get("gridspec_kw") or {},
                                         **margins.gridspec(nrows, ncols, h))
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)
    if title:
        fig.suptitle(title, fontsize=12, fontweight="bold")
    for ax in axes.flat:
        ax.grid(True, which="major", alpha=0.35)
        ax.tick_params(labelsize=9)
    return fig, axes


def to_g(x) -> np.ndarray:
    """m/s² → g."""
    return np.asarray(x) / G


def to_mm(x) -> np.ndarray:
    """m → mm."""
    return np.asarray(x) * 1e3


def pct(x: float | None, digits: int = 2) -> str:
    """A fraction as percent text (two significant digits when tiny), ``"—"`` for None."""
    if x is None:
        return "—"
    v = 100 * float(x)
    if v != 0 and abs(v) < 10 ** (-digits):
        return f"{v:.2g} %"
    return f"{v:.{digits}f} %"


def corr_pct(x: float | None) -> str:
    """A correlation coefficient as percent, with enough decimals to show how far from 100 %.
    """
    if x is None:
        return "—"
    d = 1.0 - float(x)
    if d <= 0:
        return "100 %"
    decimals = max(1, min(8, math.ceil(-math.log10(100 * d)) + 1))
    return f"{100 * float(x):.{decimals}f} %"


def legend(ax, headroom: float = 0.0, **kw) -> None:
    """A legend with the report's defaults (small, framed, best place).

    ``headroom`` raises the top of the y-axis by that fraction of its span, so a legend in an
    upper corner sits above the data instead of over it.
    """
    if headroom:
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + headroom * (hi - lo))
    kw.setdefault("loc", "best")
    ax.legend(fontsize=8, framealpha=0.9, **kw)


def plain_log_ticks(ax, axis: str = "x") -> None:
    """Label a log axis with plain numbers (0.5, 1, 2, 5, 10, 20) instead of powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    target.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    target.set_minor_formatter(NullFormatter())


def log_or_linear(ax, values) -> None:
    """Log y-axis when every value is positive and they span more than a decade."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size and np.all(v > 0) and v.max() / v.min() > 10:
        ax.set_yscale("log")


def strongest_window(acc, seconds: float = 5.0) -> tuple[int, int]:
    """(start, stop) samples of the ``seconds`` of ``acc`` (a Trace) with the most energy.

    The window maximises ``Σ a²`` over ``seconds · fs`` consecutive samples (running sum); the
    whole trace when it is shorter.
    """
    n = int(round(seconds * acc.fs))
    if n >= acc.npts:
        return 0, acc.npts
    cs = np.concatenate([[0.0], np.cumsum(acc.data ** 2)])
    start = int(np.argmax(cs[n:] - cs[:-n]))
    return start, start + n


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _pow10_label(v: float, _pos=None) -> str:
    """``10⁻³`` for an exact power of ten, nothing otherwise (plain text, no mathtext)."""
    if v <= 0:
        return ""
    e = math.log10(v)
    if abs(e - round(e)) > 1e-9:
        return ""
    e = int(round(e))
    return f"{v:g}" if -2 <= e <= 3 else "10" + str(e).translate(_SUPERSCRIPT)


def tidy_log_axes(fig) -> None:
    """Plain-text labels on every log axis of ``fig`` still using matplotlib's default.

    The default formatter typesets ``$10^{-3}$`` with mathtext, which costs more than drawing
    the rest of the figure; these labels read the same.
    """
    from matplotlib.ticker import FuncFormatter, LogFormatter, NullFormatter

    for ax in fig.axes:
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == "log" and isinstance(axis.get_major_formatter(), LogFormatter):
                axis.set_major_formatter(FuncFormatter(_pow10_label))
                axis.set_minor_formatter(NullFormatter())


def marked_minor_ticks(fig) -> None:
    """Draw the unlabelled minor ticks of every axis of ``fig`` as one marker line per axis.

    Matplotlib makes a tick object (two lines, two texts, a grid line) per minor tick, which
    on a log axis spanning eight decades is seventy of them and most of the figure's drawing
    time. The marks drawn here are those ticks' own: the same locations (the axis's minor
    locator over its final view limits), markers, size, width, colour and transform, so the
    figure looks the same. Call it once the limits are final (just before drawing).
    """
    from matplotlib import rcParams
    from matplotlib.ticker import NullFormatter, NullLocator

    marked = [(ax, axis) for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)
              if not isinstance(axis.get_minor_locator(), NullLocator)
              and isinstance(axis.get_minor_formatter(), NullFormatter)
              and rcParams[f"{axis.axis_name}tick.direction"] in ("in", "out")]
    for ax, axis in marked:  # (the others: no minor ticks, labelled ones or ticks across)
        _mark_minor(ax, axis)
    for _, axis in marked:  # after every mark: axes sharing an axis share its locator
        axis.set_minor_locator(NullLocator())


def _mark_minor(ax, axis) -> None:
    """The visible minor ticks of ``axis`` (an XAxis or YAxis of ``ax``) as a marker line."""
    from matplotlib import lines, rcParams

    name = axis.axis_name  # "x" or "y"
    lo, hi = sorted(axis.get_view_interval())
    locs = np.asarray(axis.get_minor_locator()(), dtype=float)
    locs = locs[(locs >= lo) & (locs <= hi)]
    if not locs.size:
        return
    out = rcParams[f"{name}tick.direction"] == "out"
    on = {"x": (rcParams["xtick.bottom"] and rcParams["xtick.minor.bottom"],
                rcParams["xtick.top"] and rcParams["xtick.minor.top"]),
          "y": (rcParams["ytick.left"] and rcParams["ytick.minor.left"],
                rcParams["ytick.right"] and rcParams["ytick.minor.right"])}[name]
    marks = {"x": ((lines.TICKDOWN, lines.TICKUP), 0.0, 1.0),
             "y": ((lines.TICKLEFT, lines.TICKRIGHT), 0.0, 1.0)}[name]
    for side, shown in enumerate(on):
        if not shown:
            continue
        marker = marks[0][side] if out else marks[0][1 - side]
        at = np.full(locs.size, marks[1 + side])
        xy = (locs, at) if name == "x" else (at, locs)
        transform = ax.get_xaxis_transform() if name == "x" else ax.get_yaxis_transform()
        mark = lines.Line2D(*xy, linestyle="none", marker=marker,
                            markersize=rcParams[f"{name}tick.minor.size"],
                            markeredgewidth=rcParams[f"{name}tick.minor.width"],
                            color=rcParams[f"{name}tick.color"], transform=transform,
                            clip_on=False, zorder=lines.Line2D.zorder + 0.01)
        mark.set_in_layout(False)
        ax.add_artist(mark)


def envelope(t: np.ndarray, y: np.ndarray, n: int = ENVELOPE_BUCKETS
             ) -> tuple[np.ndarray, np.ndarray]:
    """At most ``2 n`` points of (t, y) that draw the same as all of them at figure width.

    The samples are cut into ``n`` consecutive buckets of equal length (the last one shorter)
    and each bucket keeps its minimum and maximum, in time order, so every peak survives
    (min/max decimation). With :data:`ENVELOPE_BUCKETS`, a bucket is narrower than a pixel
    column of the PNG, which then shows every sample's extreme.
    """
    if y.size <= 2 * n:
        return t, y
    per = -(-y.size // n)  # samples a bucket
    buckets = -(-y.size // per)
    # the last bucket padded with its own last sample: no new extreme, and argmin/argmax
    # return the first occurrence, a real sample
    padded = np.concatenate([y, np.full(buckets * per - y.size, y[-1])]).reshape(buckets, per)
    start = np.arange(buckets) * per
    lo, hi = start + padded.argmin(axis=1), start + padded.argmax(axis=1)
    idx = np.minimum(np.sort(np.stack([lo, hi], axis=1), axis=1).ravel(), y.size - 1)
    return t[idx], y[idx]


def freeze_layout(fig) -> None:
    """Lay ``fig`` out as :func:`png_bytes` does (log labels tidied, :data:`DPI`, constrained
    layout found with the Agg renderer) and freeze it there, without drawing it: a process
    that writes only the PDF pages gets the positions the PNG has."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    tidy_log_axes(fig)
    marked_minor_ticks(fig)
    fig.set_dpi(DPI)
    FigureCanvasAgg(fig)
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
    fig.set_layout_engine("none")


def png_bytes(fig) -> bytes:
    """Draw ``fig`` once with Agg at :data:`DPI` and return it as PNG, caption margin cut off.

    The layout is frozen afterwards (constrained layout switched off with the positions it
    found), so drawing the figure again, e.g. to a PDF page, does not lay it out again.
    """
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    tidy_log_axes(fig)
    marked_minor_ticks(fig)
    fig.set_dpi(DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    keep = rgba.shape[0] - int(round(CAPTION_INCHES * DPI)) + 4
    buf = io.BytesIO()
    # zlib level 6 without the optimizer: 5x faster to encode for a file 3 % larger
    Image.fromarray(rgba[:keep, :, :3]).save(buf, format="png")
    fig.set_layout_engine("none")
    return buf.getvalue()
