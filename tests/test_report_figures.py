"""The report's figure encoding (studies/report/figures.py ``picture``): each figure is drawn once
as PNG and as SVG only when the SVG might be smaller, and the smaller of the two is kept, as if
both had been encoded."""
from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from PIL import Image

from sphfdm.studies.report import figures


def _both(fig: Figure) -> dict[str, int]:
    """Sizes (bytes) of the figure's lean SVG and lean PNG, both encoded (the rule before the shortcut)."""
    FigureCanvasAgg(fig)
    with rc_context(figures.SVG_RC):
        svg, png = io.BytesIO(), io.BytesIO()
        fig.savefig(svg, format="svg", metadata={"Date": None, "Creator": None})
        fig.savefig(png, format="png", dpi=figures.DPI, metadata={"Software": None})
    return {"image/svg+xml": len(figures._lean_svg(svg.getvalue().decode("utf-8"))),
            "image/png": len(figures._lean_png(Image.open(io.BytesIO(png.getvalue()))))}


def _sparse() -> Figure:
    fig = Figure(figsize=(3.0, 2.0), layout="constrained")
    fig.subplots().loglog([0.1, 0.05, 0.025], [1e-2, 2.5e-3, 6e-4], marker="o")
    return fig


def _dense() -> Figure:
    fig = Figure(figsize=(7.0, 3.0), layout="constrained")
    ax = fig.subplots()
    x = np.linspace(0.0, 1.0, 4000)
    for k in range(6):
        ax.plot(x, np.sin((k + 1) * 7 * x) + 0.01 * np.cos(900 * x), marker=".", markevery=7)
    return fig


def _image() -> Figure:
    fig = Figure(figsize=(4.0, 3.0))
    fig.subplots().imshow(np.random.default_rng(0).random((65, 65)), interpolation="nearest")
    return fig


def _empty() -> Figure:
    """A large figure with three long lines and nothing else: the kind whose SVG is smaller
    (antialiased diagonals cost PNG bytes, a vector line a path)."""
    fig = Figure(figsize=(7.0, 3.0))
    ax = fig.subplots()
    for k in range(3):
        ax.plot([0.0, 1.0], [0.1 * k, 1.0 - 0.05 * k])
    ax.set_axis_off()
    return fig


@pytest.mark.parametrize("make", [_sparse, _dense, _image, _empty])
def test_picture_keeps_the_smaller_encoding(make):
    sizes = _both(make())
    pic = figures.picture(make())
    assert pic.mime == min(sizes, key=sizes.get), sizes
    assert pic.data.startswith(b"\x89PNG" if pic.mime == "image/png" else b"<?xml")


@pytest.mark.parametrize("make", [_sparse, _dense, _empty])
def test_the_svg_estimate_is_below_the_svg(make):
    fig = make()
    sizes = _both(fig)  # drawn: the tick labels exist, as when picture asks
    assert figures.svg_estimate(fig) <= sizes["image/svg+xml"], sizes


def test_an_almost_empty_figure_is_vector_and_an_image_is_pixels():
    sizes = _both(_empty())
    assert sizes["image/svg+xml"] < sizes["image/png"], sizes
    assert figures.picture(_empty()).mime == "image/svg+xml"
    assert figures.picture(_image()).mime == "image/png"


def test_log_axis_labels_are_plain_text_with_superscripts():
    """Log-axis tick labels (axes and colour bars) are drawn without mathtext: '10⁻³', '2×10⁻³'."""
    fig = Figure(figsize=(4.0, 3.0), layout="constrained")
    ax = fig.subplots()
    ax.loglog([1e-3, 1e-1], [2e-3, 4e-3])  # y within one decade: labelled minor ticks
    image = ax.inset_axes((0.6, 0.6, 0.3, 0.3)).imshow([[1e-6, 1e-3]], norm=LogNorm())
    fig.colorbar(image, ax=ax)
    figures.picture(fig)
    labels = [t.get_text() for a in fig.axes for axis in (a.xaxis, a.yaxis)
              for t in axis.get_ticklabels(which="both") if t.get_text()]
    assert labels and not any("$" in t for t in labels), labels
    assert {"10⁻³", "10⁻¹"} <= set(labels) and any("×10⁻³" in t for t in labels), labels
    assert figures.PlainLogFormatter()(1e5) == "10⁵" and figures.PlainLogFormatter()(-1e-2) == "−10⁻²"


@pytest.mark.parametrize("levels", [(9, 17, 25, 33, 49, 65), (5, 9, 17, 25, 33, 49, 65, 97, 129), (17, 33, 65, 129, 257, 513)])
def test_x_tick_labels_at_the_levels_do_not_overlap(levels):
    """The convergence figures' x ticks at the levels' dx (``_log_ticks``): on the two panels of a
    7 in figure, no two labels overlap once drawn (a gap of at least 1 px), and the coarsest level
    and at least two others keep theirs."""
    dx = 1.0 / (np.array(levels, float) - 1)
    fig = figures._figure(3.6)
    axes = fig.subplots(1, 2)
    for ax in axes:
        ax.loglog(dx, dx ** 2, marker="o")
        figures._log_ticks(ax, dx)
        ax.set_xlabel("dx (m)")
    figures.picture(fig)  # drawn, with the constrained layout
    renderer = fig.canvas.get_renderer()
    for ax in axes:
        labels = sorted((t for t in ax.xaxis.get_ticklabels() if t.get_text()),
                        key=lambda t: t.get_window_extent(renderer).x0)
        boxes = [t.get_window_extent(renderer) for t in labels]
        assert all(a.x1 + 1 <= b.x0 for a, b in zip(boxes, boxes[1:])), [t.get_text() for t in labels]
        shown = {t.get_text() for t in labels}
        assert figures._tick_text(dx[0]) in shown and len(shown) >= 3, shown


@pytest.mark.parametrize("make", [_sparse, _dense, _image, _empty,
                                  lambda: figures._figure(3.6 + 0.17 * 5)])  # 489.5 px high: the size's whole part
def test_the_pixels_are_those_the_png_would_hold(make):
    """``_pixels`` (the raw RGBA drawing that ``_lean_png`` quantises) equals the decoded PNG of
    ``savefig(format="png")`` pixel for pixel, so skipping matplotlib's PNG changes no figure."""
    fig = make()  # a figure of its own for each way: a second draw may lay a figure out anew
    FigureCanvasAgg(fig)
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=figures.DPI)
    expected = np.asarray(Image.open(io.BytesIO(png.getvalue())).convert("RGBA"))
    other = make()
    FigureCanvasAgg(other)
    got = np.asarray(figures._pixels(other))
    assert got.shape == expected.shape and np.array_equal(got, expected)
