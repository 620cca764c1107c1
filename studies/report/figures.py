"""Report figures (matplotlib, Agg, no pyplot state): PNG bytes from stored families and fields.

Every method declares its colour (Okabe–Ito, colour-blind safe), marker and line style
(``Method.style``), so a method looks the same in every figure and stays distinguishable in grey
print; a method without one (a plugin, or one no longer installed) gets a spare style.
``StyleBook`` derives the look of option variants of a method (raw vs normalised, κ, scheme) from
it once per report: variant 0 (the method's default options) is drawn as the method's style;
further variants keep the colour and marker, with open markers and their own dash pattern. Units: dx and x, y, s in m; t and wall time in s; errors and T in K.
"""
from __future__ import annotations

import base64
import functools
import io
import json
import math
import re
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np
from matplotlib import rc_context, rcParams
from matplotlib.font_manager import FontProperties
from matplotlib.axis import Axis
from PIL import Image
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection, TriMesh
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import (FixedLocator, FuncFormatter, LogFormatterSciNotation, LogLocator, NullFormatter,
                               NullLocator)
from matplotlib.text import Text
from matplotlib.tri import Triangulation

from ...core import registry
from ..claims import metric_fit
from ..orders import AsymptoticFit
from ..tables import Family

_SPARE = [{"color": c, "marker": m, "linestyle": "-"} for c, m in
          (("#F0E442", "h"), ("#999999", "p"), ("#882255", "<"), ("#44AA99", ">"))]
VARIANT_DASHES = [(0, (4, 2)), (0, (1, 1.2)), (0, (6, 2, 1, 2)), (0, (2, 2, 6, 2)), (0, (8, 2)),
                  (0, (1, 3)), (0, (3, 3)), (0, (6, 1, 1, 1, 1, 1))]
DPI = 110
"""PNG resolution (pixels per inch at print size): ~4.3 px per mm on A4, where the vector form is larger."""
WIDTH = 7.0  # inches: A4 portrait between 14 mm margins is 7.17 in, so a figure prints at ≥ 100 % of its size
MIN_PT = 7.0
"""The smallest text in a figure (pt at the figure's size, so at print size too): ticks, legends, titles."""


def _options_key(options: dict) -> str:
    return json.dumps(options, sort_keys=True, default=str)


class StyleBook:
    """The line style of every family of a report, fixed once from the methods' styles."""

    def __init__(self, families: Iterable[Family]):
        variants: dict[str, list[str]] = {}
        for f in families:
            keys = variants.setdefault(f.method, [])
            k = _options_key(f.options)
            if k not in keys:
                keys.append(k)
        self._variant = {}
        for method, keys in variants.items():
            keys.sort(key=lambda k: (k != "{}", k))
            for i, k in enumerate(keys):
                self._variant[(method, k)] = i
        self._spare: dict[str, dict] = {}
        for method in variants:  # fixed here, in the families' order: figures drawn apart agree
            if self._declared(method) is None:
                self._spare[method] = _SPARE[len(self._spare) % len(_SPARE)]

    @staticmethod
    def _declared(method: str) -> dict | None:
        declared = registry.methods().get(method)
        if declared is not None and {"color", "marker", "linestyle"} <= set(declared.style):
            return dict(declared.style)
        return None

    def method_style(self, method: str) -> dict:
        declared = self._declared(method)
        if declared is not None:
            return declared
        if method not in self._spare:
            self._spare[method] = _SPARE[len(self._spare) % len(_SPARE)]
        return dict(self._spare[method])

    def style(self, family: Family) -> dict:
        base = self.method_style(family.method)
        i = self._variant.get((family.method, _options_key(family.options)), 0)
        out = {"color": base["color"], "marker": base["marker"], "linestyle": base["linestyle"],
               "markersize": 5, "linewidth": 1.4, "markerfacecolor": base["color"],
               "markeredgecolor": base["color"]}
        if i:
            out.update(markerfacecolor="white", linestyle=VARIANT_DASHES[(i - 1) % len(VARIANT_DASHES)],
                       linewidth=1.2)
        return out


@dataclass(frozen=True)
class Picture:
    """An encoded figure: its bytes, MIME type, width (inches at print size) and its smallest text (pt)."""

    data: bytes
    mime: str
    width_in: float
    text_pt: float

    def data_uri(self) -> str:
        return f"data:{self.mime};base64," + base64.b64encode(self.data).decode("ascii")

    def text_attr(self) -> str:
        """The smallest text as the page writes it (``data-text-pt``)."""
        return f"{self.text_pt:.1f}"


def smallest_text(fig: Figure) -> float:
    """The size (pt) of the smallest visible, non-empty text of ``fig`` (ticks, labels, legends, titles)."""
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    return float(min(sizes)) if sizes else math.inf


SVG_RC = {"svg.fonttype": "none", "svg.hashsalt": "sphfdm", "font.family": "sans-serif",
          "font.sans-serif": ["DejaVu Sans"]}
"""Text as text in one named font (the page's), and ids that do not change from run to run."""


def _lean_svg(text: str) -> bytes:
    """Matplotlib's SVG without what a data URI does not need: indentation, the descriptive ids of
    groups (nothing refers to them), coordinates beyond 0.01 pt."""
    text = re.sub(r"\n\s+", "\n", text)
    text = re.sub(r'<g id="[^"]*"', "<g", text)
    text = re.sub(r"(\d\.\d\d)\d+", r"\1", text)
    return text.encode("utf-8")


def _pixels(fig: Figure) -> Image.Image:
    """The figure drawn at ``DPI`` as RGBA pixels: what ``savefig(format="png")`` would encode,
    without the encoding that ``_lean_png`` would undo (the pixel size as matplotlib's canvas
    takes it, the whole part of the figure's size times the dpi)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="rgba", dpi=DPI)
    size = tuple(int(v * DPI) for v in fig.get_size_inches())
    return Image.frombuffer("RGBA", size, buf.getbuffer(), "raw", "RGBA", 0, 1)


def _lean_png(image: Image.Image) -> bytes:
    """The image as PNG with a palette of at most 256 colours (no dithering): a third of the size
    of the full-colour one for line plots and colour maps alike."""
    image = image.convert("RGB")
    out = io.BytesIO()
    image.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(out, "PNG",
                                                                                             optimize=True)
    return out.getvalue()


SVG_BYTES = (900, 100)
"""About the fewest bytes of ``_lean_svg``'s output: the header, style and clip paths of any
figure, and each drawn artist (a path, a marker ``<use>`` (every tick mark is one) or a text);
measured 114–170 per artist on line plots."""


def svg_estimate(fig: Figure) -> float:
    """About the fewest bytes of the figure's SVG, from its visible lines, markers (thinned by
    ``markevery``), collection paths and texts, without drawing it (``SVG_BYTES``); infinite for
    a figure with an image or a triangle mesh, whose SVG holds the same pixels base64-encoded or
    a path per triangle. The SVG is encoded only when it might be smaller than the PNG."""
    def drawn(artist):
        if not artist.get_visible() or (isinstance(artist, Axis) and not artist.axes.axison):
            return
        yield artist
        for child in artist.get_children():
            yield from drawn(child)

    count = 0
    for artist in drawn(fig):
        if isinstance(artist, (AxesImage, TriMesh)):
            return math.inf
        if isinstance(artist, Text):
            count += bool(artist.get_text().strip())
        elif isinstance(artist, Collection):
            count += len(artist.get_paths())
        elif isinstance(artist, Line2D) and (n := len(artist.get_xdata(orig=False))):
            count += artist.get_linestyle() not in ("None", "", " ", "none")
            if artist.get_marker() not in ("None", "", " ", "none", None):
                every = artist.get_markevery()
                count += math.ceil(n / every) if isinstance(every, int) and every > 0 else n
    return SVG_BYTES[0] + SVG_BYTES[1] * count


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_MATHTEXT = re.compile(r"\$\\mathdefault\{(-?)(?:([0-9.]+)\\times)?([0-9.]+)(?:\^\{(-?[0-9]+)\})?\}\$")


class PlainLogFormatter(LogFormatterSciNotation):
    """Matplotlib's log-axis labels ('10^{-3}', '2×10^{-3}') written as plain text with Unicode
    superscripts ('10⁻³', '2×10⁻³'; DejaVu Sans has the glyphs), so that drawing them needs no
    mathtext parser (a quarter of the report's figure time went to parsing tick labels). A label
    of another form is kept as it is."""

    def __call__(self, x, pos=None):
        text = super().__call__(x, pos)
        m = _MATHTEXT.fullmatch(text)
        if m is None:
            return text
        sign, coeff, base, exponent = m.groups()
        return ("−" if sign else "") + (f"{coeff}×" if coeff else "") + base + (exponent or "").translate(_SUPERSCRIPT)


def plain_log_labels(fig: Figure) -> None:
    """Replace matplotlib's default log-axis formatter by ``PlainLogFormatter`` on every axis of
    ``fig`` (colour bars included); formatters a figure chose itself stay."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for get, put in ((axis.get_major_formatter, axis.set_major_formatter),
                             (axis.get_minor_formatter, axis.set_minor_formatter)):
                f = get()
                if type(f) is LogFormatterSciNotation:
                    put(PlainLogFormatter(f._base, f.labelOnlyBase, f.minor_thresholds, f._linthresh))


POOL: ContextVar = ContextVar("figure_pool", default=None)
"""The ``figure_pool.FigurePool`` that ``picture`` hands figures to while a report is written
(``figure_pool.rendering``); None: each figure is encoded at once."""


def drawn_in_pool(function: Callable[..., "Picture | None"]) -> Callable[..., "Picture | None"]:
    """A module-level figure function (returning ``picture(fig)`` or None) that, while a figure pool
    is active, runs in the pool's workers: the call returns a placeholder (``figure_pool``), and the
    main process neither builds nor pickles the figure. Its arguments must not be changed by it."""
    @functools.wraps(function)
    def call(*args, **kwargs):
        pool = POOL.get()
        return function(*args, **kwargs) if pool is None else pool.call(call, args, kwargs)
    return call


def picture(fig: Figure):
    """The figure encoded (``encode``), or, while a figure pool is active, a placeholder for it
    that the pool fills in when the page is complete (``figure_pool``)."""
    pool = POOL.get()
    return encode(fig) if pool is None else pool.submit(fig)


def encode(fig: Figure) -> Picture:
    """The figure as PNG at ``DPI`` or as SVG (text kept as text, so it stays small and sharp),
    whichever is smaller: line plots with few points are smaller as vectors, images and dense
    curves as pixels. The figure is drawn as PNG, and as SVG too only where ``svg_estimate`` is
    below the PNG's size (a report of the paper's size draws each figure once)."""
    FigureCanvasAgg(fig)
    plain_log_labels(fig)
    width = float(fig.get_figwidth())
    with rc_context(SVG_RC):
        pixels = _pixels(fig)
        text = smallest_text(fig)  # after drawing: the tick labels exist
        raster = Picture(_lean_png(pixels), "image/png", width, text)
        if svg_estimate(fig) > len(raster.data):
            return raster
        buf = io.BytesIO()
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
        svg = Picture(_lean_svg(buf.getvalue().decode("utf-8")), "image/svg+xml", width, text)
    return min((svg, raster), key=lambda p: len(p.data))


def _figure(height: float, width: float = WIDTH) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


def _finite_positive(x, y) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    return x[ok], y[ok]


def _tick_text(v: float, _pos=None) -> str:
    return f"{v:.3g}"


TICK_GAP_PT = 4.0
"""Least space (pt) between two x tick labels of a log axis (``_spaced``)."""


def _spaced(ax, values: np.ndarray) -> np.ndarray:
    """``values`` (positive, ascending) less each one whose label would come within ``TICK_GAP_PT``
    of the label of the next coarser one kept, the coarsest kept first: on the axis' log scale
    at its width before layout (the constrained layout widens a convergence figure's panels, so
    this errs on the side of space), labels as ``_tick_text`` writes them, 0.6 em a character.
    Levels that do not halve (n = 9, 17, 25, 33, 49, 65) crowd the fine end."""
    lo, hi = ax.get_xlim()
    width_pt = ax.get_position().width * ax.figure.get_figwidth() * 72.0
    per_decade = width_pt / math.log10(hi / lo) if hi > lo > 0 else math.inf
    size = FontProperties(size=rcParams["xtick.labelsize"]).get_size_in_points()

    def half(v: float) -> float:
        return 0.3 * size * len(_tick_text(v))
    kept: list[float] = []
    for v in values[::-1]:
        if not kept or math.log10(kept[-1] / v) * per_decade >= half(kept[-1]) + half(v) + TICK_GAP_PT:
            kept.append(float(v))
    return np.array(kept[::-1])


def _log_ticks(ax, x_values: Sequence[float] | None = None) -> None:
    """Few, non-overlapping ticks on log axes (call after plotting): x at the given values (e.g.
    the levels' dx) as far as their labels do not crowd (``_spaced``), else decades with unlabelled minor ticks; y over several decades: minor
    ticks at 2 and 5 only, unlabelled (many labelled minor ticks are slow and overlap)."""
    if x_values is not None and len(x_values):
        vals = _spaced(ax, np.unique(np.asarray(x_values, float)))
        ax.xaxis.set_major_locator(FixedLocator(vals))
        ax.xaxis.set_major_formatter(FuncFormatter(_tick_text))
        ax.xaxis.set_minor_locator(NullLocator())
    else:
        ax.xaxis.set_minor_formatter(NullFormatter())
    lo, hi = ax.get_ylim()
    if ax.get_yscale() == "log" and lo > 0 and hi / lo > 100:  # several decades: sparse minor ticks
        ax.yaxis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0), numticks=12))
        ax.yaxis.set_minor_formatter(NullFormatter())


def fit_label(fit: AsymptoticFit) -> str:
    """'2.07±0.14', '1.75 (2 lv)', with ' floor'/' diverging' appended; 'n/a' without a fit."""
    if fit.fit is None:
        return "n/a"
    f = fit.fit
    text = f"{f.order:.2f}±{f.half_width:.2f}" if np.isfinite(f.half_width) else f"{f.order:.2f} ({f.n_points} lv)"
    return text + (f" {fit.status}" if fit.status in ("floor", "diverging") else "")


def _reference_slopes(ax, xs: list[np.ndarray], ys: list[np.ndarray], x_is_dx: bool = True) -> None:
    if not xs:
        return
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    x0, x1 = float(x.min()), float(x.max())
    if not x1 > x0:
        return
    y0 = float(y.min()) * 0.5
    grid = np.array([x0, x1])
    for p, ls in ((1, (0, (2, 2))), (2, (0, (6, 2)))):
        ref = y0 * (grid / x0) ** p
        ax.plot(grid, ref, color="0.45", linewidth=0.9, linestyle=ls, zorder=1)
        ax.annotate(f"slope {p}", (grid[-1], ref[-1]), textcoords="offset points", xytext=(3, 0),
                    fontsize=MIN_PT, color="0.3", va="center")


@drawn_in_pool
def convergence_figure(fams: Sequence[Family], book: StyleBook,
                       extra_metric: tuple[str, str] | None = None, compact: bool = False) -> Picture | None:
    """Log-log error vs dx: L∞ and band L∞ (or ``extra_metric`` = (record key, title)) panels,
    fitted orders in the legend, reference slopes 1 and 2; ``compact``: shorter, the legend in two
    columns (the case sections, one page per case)."""
    panels = [("linf", "L∞ error (K)"), ("band_linf", "boundary-band L∞ error (K)")]
    if extra_metric is not None:
        panels[1] = extra_metric
    data = []
    for f in fams:
        cols = []
        for key, _ in panels:
            vals = getattr(f, key) if key in ("linf", "band_linf") else np.array(
                [np.nan if r.get(key) is None else float(r[key]) for r in f.records])
            cols.append(_finite_positive(f.dx, vals))
        data.append(cols)
    if not any(c[0].size for cols in data for c in cols):
        return None
    fig = _figure(2.2 + 0.08 * len(fams) if compact else 3.6 + 0.17 * len(fams))
    axes = fig.subplots(1, 2)
    handles = []
    for f, cols in zip(fams, data):
        second = metric_fit(f, panels[1][0])
        label = f"{f.label}: p∞ {fit_label(f.fit)}; p₂ {fit_label(second)}"
        st = book.style(f)
        line = None
        for ax, (x, y) in zip(axes, cols):
            if x.size:
                (line,) = ax.loglog(x, y, **st, label=label)
        if line is not None:
            handles.append(line)
    for ax, (key, title), i in zip(axes, panels, range(2)):
        xs = [cols[i][0] for cols in data if cols[i][0].size]
        ys = [cols[i][1] for cols in data if cols[i][1].size]
        _reference_slopes(ax, xs, ys)
        _log_ticks(ax, np.concatenate(xs) if xs else None)
        ax.set_xlabel("dx (m)")
        ax.set_ylabel(title)
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
        if not xs:
            ax.text(0.5, 0.5, "no stored values", transform=ax.transAxes, ha="center", va="center")
    fig.legend(handles=handles, loc="outside lower center", ncol=2 if compact else 1, fontsize=MIN_PT, frameon=False,
               title=f"fitted orders: p∞ = L∞, p₂ = {'band L∞' if extra_metric is None else extra_metric[1]}",
               title_fontsize=MIN_PT)
    return picture(fig)


def _sorted_1d(field: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    x = np.asarray(field["nodes"], float)[:, 0]
    order = np.argsort(x, kind="stable")
    exact = None if field.get("exact") is None else np.asarray(field["exact"], float)[order]
    return x[order], np.asarray(field["values"], float)[order], exact


def _shade(ax, intervals: Sequence[tuple[float, float]], label: bool = True) -> None:
    for i, (a, b) in enumerate(intervals):
        ax.axvspan(a, b, facecolor="0.88", edgecolor="0.6", hatch="///", linewidth=0.0, zorder=0,
                   label="boundary/interface band (2h)" if (label and i == 0) else None)


@drawn_in_pool
def profile_figure_1d(entries: Sequence[tuple[Family, dict]], book: StyleBook,
                      bands: Sequence[tuple[float, float]] = ()) -> Picture:
    """T(x, t_end) numerical vs exact (left) and |T − T_exact| along x (log, right), finest level per family."""
    has_exact = any(fd.get("exact") is not None for _, fd in entries)
    fig = _figure(2.6 + 0.1 * len(entries))
    axes = fig.subplots(1, 2 if has_exact else 1, squeeze=False)[0]
    ax = axes[0]
    exact_drawn = False
    for fam, fd in entries:
        x, v, ex = _sorted_1d(fd)
        st = book.style(fam)
        every = max(1, len(x) // 40)
        ax.plot(x, v, **{**st, "linewidth": 0.9}, markevery=every, label=f"{fam.label}, n={int(fam.n[-1])}")
        if ex is not None and not exact_drawn:
            ax.plot(x, ex, color="black", linewidth=2.2, alpha=0.35, label="exact", zorder=0)
            exact_drawn = True
    ax.set_ylabel("T at t_end (K)")
    ax.grid(True, linewidth=0.3, color="0.85")
    handles, labels = ax.get_legend_handles_labels()
    if has_exact:
        ax = axes[1]
        _shade(ax, bands)
        lows = []
        for fam, fd in entries:
            x, v, ex = _sorted_1d(fd)
            if ex is None:
                continue
            err = np.abs(v - ex)
            ok = np.isfinite(err) & (err > 0)
            st = book.style(fam)
            ax.semilogy(x[ok], err[ok], **{**st, "linewidth": 0.9, "markersize": 3},
                        markevery=max(1, int(ok.sum()) // 40))
            if ok.any():
                lows.append(float(np.percentile(err[ok], 5)))
        _error_floor_ylim(ax, lows)
        _log_ticks(ax)
        ax.set_ylabel("|T − T_exact| (K)")
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
        h2, l2 = ax.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    for ax in axes:
        ax.set_xlabel("x (m)")
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=MIN_PT, frameon=False)
    return picture(fig)


def _error_floor_ylim(ax, lows: Sequence[float]) -> None:
    """Keep round-off zeros (1e-16 at held Dirichlet nodes) from squashing the plot."""
    if lows:
        top = ax.get_ylim()[1]
        ax.set_ylim(bottom=max(0.3 * min(lows), top * 1e-10))


def _grid(field: dict):
    nodes = np.asarray(field["nodes"], float)
    x, y = nodes[:, 0], nodes[:, 1]
    ux, uy = np.unique(x), np.unique(y)
    return x, y, ux, uy, ux.size * uy.size == x.size


def _midline(field: dict):
    x, y, ux, uy, _ = _grid(field)
    mid = 0.5 * (y.min() + y.max())
    y0 = uy[np.argmin(np.abs(uy - mid))]
    on = np.isclose(y, y0)
    order = np.argsort(x[on])
    values = np.asarray(field["values"], float)[on][order]
    exact = None if field.get("exact") is None else np.asarray(field["exact"], float)[on][order]
    return float(y0), x[on][order], values, exact


@drawn_in_pool
def profile_figure_2d(entries: Sequence[tuple[Family, dict]], book: StyleBook,
                      bands: Sequence[tuple[float, float]] = ()) -> Picture:
    """Midline y ≈ Ly/2: T numerical vs exact, and |T − T_exact| along x (log)."""
    has_exact = any(fd.get("exact") is not None for _, fd in entries)
    fig = _figure(3.4 + 0.12 * len(entries))
    axes = fig.subplots(1, 2 if has_exact else 1, squeeze=False)[0]
    exact_drawn = False
    y0 = None
    for fam, fd in entries:
        y0, x, v, ex = _midline(fd)
        st = book.style(fam)
        every = max(1, len(x) // 30)
        axes[0].plot(x, v, **{**st, "linewidth": 0.9}, markevery=every, label=f"{fam.label}, n={int(fam.n[-1])}")
        if ex is not None and not exact_drawn:
            axes[0].plot(x, ex, color="black", linewidth=2.2, alpha=0.35, label="exact", zorder=0)
            exact_drawn = True
        if has_exact and ex is not None:
            err = np.abs(v - ex)
            ok = np.isfinite(err) & (err > 0)
            axes[1].semilogy(x[ok], err[ok], **{**st, "linewidth": 0.9, "markersize": 3},
                             markevery=max(1, int(ok.sum()) // 30))
    axes[0].set_title(f"midline y = {y0:.3g} m", fontsize=8)
    axes[0].set_ylabel("T at t_end (K)")
    if has_exact:
        _shade(axes[1], bands, label=False)
        _log_ticks(axes[1])
        axes[1].set_ylabel("|T − T_exact| (K)")
        axes[1].set_title("pointwise error on the midline (hatched: band)", fontsize=8)
    for ax in axes:
        ax.set_xlabel("x (m)")
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=MIN_PT, frameon=False)
    return picture(fig)


@drawn_in_pool
def error_maps_2d(entries: Sequence[tuple[Family, dict]], band_widths: Sequence[float | None],
                  per_row: int = 4, interface_x: float | None = None) -> Picture | None:
    """|T − T_exact| maps at the finest level per family on one shared log colour scale (so the
    methods compare at a glance): the inner edge of the 2h band dashed (and the 2h strip around
    an interface x = a), the largest error marked ×. Lattice fields are drawn as images; others
    (FEM P2 nodes, jittered particles) by triangulation."""
    entries = [(f, fd, bw) for (f, fd), bw in zip(entries, band_widths) if fd.get("exact") is not None]
    if not entries:
        return None
    errors = [np.abs(np.asarray(fd["values"], float) - np.asarray(fd["exact"], float)) for _, fd, _ in entries]
    positive = np.concatenate([e[np.isfinite(e) & (e > 0)] for e in errors])
    vmax = float(positive.max()) if positive.size else 1.0
    vmin = max(float(positive.min()) if positive.size else vmax * 1e-6, vmax * 1e-5)
    norm = LogNorm(vmin=vmin, vmax=vmax)
    rows = math.ceil(len(entries) / per_row)
    cols = min(per_row, len(entries))
    width = WIDTH if cols > 1 else WIDTH * 0.45
    panel = min(1.6, 0.84 * width / cols)          # a square panel (in), the colour bar right of them
    height = rows * (panel + 0.32) + 0.1
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(left=0.04, right=0.88, bottom=0.05 / height, top=1 - 0.32 / height, wspace=0.08,
                        hspace=0.32 / panel)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes[len(entries):]:
        ax.set_visible(False)
    image = None
    for ax, (fam, fd, bw), err in zip(axes, entries, errors):
        x, y, ux, uy, tensor = _grid(fd)
        shown = np.where(np.isfinite(err) & (err > 0), err, vmin)
        if tensor:
            order = np.lexsort((x, y))
            image = ax.imshow(shown[order].reshape(uy.size, ux.size), origin="lower", norm=norm, cmap="viridis",
                              extent=(ux[0], ux[-1], uy[0], uy[-1]), interpolation="nearest")
        else:
            image = ax.tripcolor(Triangulation(x, y), shown, norm=norm, cmap="viridis", shading="gouraud")
        if bw:
            x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
            if x1 - x0 > 2 * bw and y1 - y0 > 2 * bw:
                ax.add_patch(Rectangle((x0 + bw, y0 + bw), x1 - x0 - 2 * bw, y1 - y0 - 2 * bw, fill=False,
                                       edgecolor="white", linestyle=(0, (4, 2)), linewidth=0.8))
            if interface_x is not None:
                for edge in (interface_x - bw, interface_x + bw):
                    ax.axvline(edge, color="white", linestyle=(0, (4, 2)), linewidth=0.8)
        if np.any(np.isfinite(err)):
            worst = int(np.nanargmax(np.where(np.isfinite(err), err, -np.inf)))
            ax.plot([x[worst]], [y[worst]], marker="x", color="red", markersize=6, mew=1.4)
        ax.set_aspect("equal")
        ax.set_title(f"{fam.label}\nn={int(fam.n[-1])}", fontsize=MIN_PT)
        ax.set_xticks([])
        ax.set_yticks([])
    bar = fig.colorbar(image, cax=fig.add_axes((0.9, 0.1, 0.02, 0.8)))
    bar.set_label("|T − T_exact| (K), all panels", fontsize=MIN_PT)
    bar.ax.tick_params(labelsize=MIN_PT)
    return picture(fig)


@drawn_in_pool
def front_figure(entries: Sequence[tuple[Family, dict]], book: StyleBook,
                 exact_front: Callable[[np.ndarray], np.ndarray] | None) -> Picture | None:
    """Front position s(t) (m) vs t (s), numerical vs exact, and |s − s_exact| (log)."""
    entries = [(f, fd) for f, fd in entries if "front_t" in fd.get("extra", {}) and "front_s" in fd.get("extra", {})]
    if not entries:
        return None
    fig = _figure(3.2)
    axes = fig.subplots(1, 2 if exact_front is not None else 1, squeeze=False)[0]
    t_all = []
    for fam, fd in entries:
        t = np.asarray(fd["extra"]["front_t"], float)
        s = np.asarray(fd["extra"]["front_s"], float)
        t_all.append(t)
        st = book.style(fam)
        every = max(1, len(t) // 25)
        axes[0].plot(t, s, **{**st, "linewidth": 0.9}, markevery=every, label=f"{fam.label}, n={int(fam.n[-1])}")
        if exact_front is not None:
            err = np.abs(s - np.asarray(exact_front(t), float))
            ok = np.isfinite(err) & (err > 0)
            axes[1].semilogy(t[ok], err[ok], **{**st, "linewidth": 0.9, "markersize": 3},
                             markevery=max(1, int(ok.sum()) // 25))
    if exact_front is not None:
        t = np.linspace(min(a.min() for a in t_all), max(a.max() for a in t_all), 200)
        axes[0].plot(t, exact_front(t), color="black", linewidth=2.2, alpha=0.35, label="exact", zorder=0)
        axes[1].set_ylabel("|s − s_exact| (m)")
        _log_ticks(axes[1])
    axes[0].set_ylabel("front position s (m)")
    axes[0].legend(fontsize=MIN_PT, frameon=False)
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
    return picture(fig)


@drawn_in_pool
def kappa_figure(series: Sequence[tuple[str, dict, list[tuple[float, float, float, float, float]]]]) -> Picture:
    """Per series (label, style, [(κ, finest L∞, order, ci_low, ci_high)]): error and order vs κ."""
    fig = _figure(3.1)
    ax_e, ax_p = fig.subplots(1, 2)
    for label, st, rows in series:
        rows = sorted(rows)
        k = np.array([r[0] for r in rows])
        e = np.array([r[1] for r in rows])
        p = np.array([r[2] for r in rows])
        lo = np.array([r[3] for r in rows])
        hi = np.array([r[4] for r in rows])
        ax_e.semilogy(k, e, **st, label=label)
        yerr = np.vstack([np.where(np.isfinite(lo), p - lo, 0), np.where(np.isfinite(hi), hi - p, 0)])
        ax_p.errorbar(k, p, yerr=yerr, capsize=3, **st, label=label)
    ax_p.axhline(2.0, color="0.45", linewidth=0.9, linestyle=(0, (6, 2)))
    kappas = sorted({r[0] for _, _, rows in series for r in rows})
    _log_ticks(ax_e)
    for ax in (ax_e, ax_p):
        ax.xaxis.set_major_locator(FixedLocator(kappas))
        ax.xaxis.set_major_formatter(FuncFormatter(_tick_text))
    ax_e.set_ylabel("L∞ error at the finest level (K)")
    ax_p.set_ylabel("fitted L∞ order (95 % CI)")
    for ax in (ax_e, ax_p):
        ax.set_xlabel("κ = h/dx (–)")
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
    ax_p.legend(fontsize=MIN_PT, frameon=False)
    return picture(fig)


@drawn_in_pool
def work_precision_figure(fams: Sequence[Family], book: StyleBook) -> Picture | None:
    """L∞ error (K) vs stored wall time (s), log-log, one line per family."""
    fig = _figure(3.4 + 0.15 * len(fams), WIDTH * 0.75)
    ax = fig.subplots()
    drawn = False
    for f in fams:  # joined coarse → fine, so a slow first (JIT) run shows as a hook
        x, y = _finite_positive(f.wall_s, f.linf)
        if x.size:
            ax.loglog(x, y, **book.style(f), label=f.label)
            drawn = True
    if not drawn:
        return None
    ax.set_xlabel("wall time per run (s)")
    ax.set_ylabel("L∞ error (K)")
    _log_ticks(ax)
    ax.grid(True, which="major", linewidth=0.3, color="0.85")
    fig.legend(loc="outside lower center", fontsize=MIN_PT, frameon=False, ncol=2)
    return picture(fig)


@drawn_in_pool
def cost_figure(points: dict[str, list[tuple[float, float]]], book: StyleBook) -> Picture | None:
    """Wall time per run (s) against unknowns, log-log, one set of points per method (the 2D runs
    of a study at default options), with slope-1 and slope-2 guides: what a level costs."""
    if not any(points.values()):
        return None
    fig = _figure(3.4, WIDTH * 0.75)
    ax = fig.subplots()
    for method, pts in sorted(points.items()):
        pts = sorted(p for p in pts if p[0] > 0 and p[1] > 0)
        if pts:
            st = book.method_style(method)
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker=st["marker"], color=st["color"],
                      linestyle="none", markersize=4, label=method)
    lo, hi = ax.get_xlim()
    ylo = ax.get_ylim()[0]
    for slope, label in ((1, "∝ N"), (2, "∝ N²")):
        xs = np.array([lo * 3, hi / 3])
        ax.loglog(xs, ylo * 3 * (xs / xs[0]) ** slope, color="0.6", linewidth=0.8, linestyle=(0, (3, 2)))
        ax.annotate(label, (xs[1], ylo * 3 * (xs[1] / xs[0]) ** slope), fontsize=MIN_PT, color="0.45")
    ax.set_xlabel("unknowns N")
    ax.set_ylabel("wall time per run (s)")
    ax.grid(True, which="major", linewidth=0.3, color="0.85")
    fig.legend(loc="outside lower center", fontsize=MIN_PT, frameon=False, ncol=4)
    return picture(fig)


LAPLACIAN_STYLE = {"eq5": ("#0072B2", "o", "-"), "eq4": ("#D55E00", "s", "--"), "fatehi": ("#009E73", "D", ":")}


@drawn_in_pool
def disorder_figure(points, fem_errors: dict) -> Picture | None:
    """Left: fitted L∞ order against jitter (median over seeds, bars min..max) per Laplacian and κ;
    right: finest-level L∞ error against jitter, with the FEM P1 error at the same n for scale
    (``fem_errors``: (case, n) -> error). One line per (case, κ, Laplacian)."""
    if not points:
        return None
    fig = _figure(4.3)
    ax_p, ax_e = fig.subplots(1, 2)
    groups: dict = {}
    for p in points:
        groups.setdefault((p.case, p.kappa, p.laplacian), []).append(p)
    dashes = [(0, ()), (0, (4, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2))]
    kappas = sorted({k for _, k, _ in groups})
    cases = sorted({c for c, _, _ in groups})
    for (case, kappa, lap), pts in sorted(groups.items()):
        pts.sort(key=lambda p: p.jitter)
        color, marker, _ = LAPLACIAN_STYLE.get(lap, ("#777777", "x", "-"))
        st = {"color": color, "marker": marker, "linestyle": dashes[kappas.index(kappa) % len(dashes)],
              "markersize": 4, "linewidth": 1.1,
              "markerfacecolor": color if cases.index(case) == 0 else "white", "markeredgecolor": color}
        E = np.array([p.jitter for p in pts])
        for ax, values in ((ax_p, [p.orders for p in pts]), (ax_e, [p.finest_errors for p in pts])):
            med = np.array([np.nanmedian(v) if np.any(np.isfinite(v)) else np.nan for v in values])
            lo = np.array([np.nanmin(v) if np.any(np.isfinite(v)) else np.nan for v in values])
            hi = np.array([np.nanmax(v) if np.any(np.isfinite(v)) else np.nan for v in values])
            ok = np.isfinite(med)
            if ok.any():
                ax.errorbar(E[ok], med[ok], yerr=np.vstack([med[ok] - lo[ok], hi[ok] - med[ok]]), capsize=2,
                            label=f"{case} κ={kappa:g} {lap}", **st)
    for (case, n), err in sorted(fem_errors.items()):
        ax_e.axhline(err, color="#E69F00", linewidth=0.9, linestyle=(0, (5, 1.5)))
        ax_e.annotate(f"fem-p1 {case} n={n}", (0, err), fontsize=MIN_PT, color="#E69F00", va="bottom")
    ax_p.axhline(2.0, color="0.45", linewidth=0.9, linestyle=(0, (6, 2)))
    ax_e.set_yscale("log")
    shown = [v for p in points for v in p.finest_errors if np.isfinite(v) and v > 0] + list(fem_errors.values())
    high = max(shown)
    ax_e.set_ylim(0.3 * min(shown), min(10.0, 3.0 * high))
    if high > 10.0:  # a diverging operator (eq4) would squash the others: clip, and say so
        ax_e.text(0.02, 0.97, "off scale above 10 K: diverging runs", transform=ax_e.transAxes, fontsize=MIN_PT, va="top")
    orders = [v for p in points for v in p.orders if np.isfinite(v)]
    ax_p.set_ylim(-1.0, 3.0)
    if orders and min(orders) < -1.0:
        ax_p.text(0.02, 0.03, "off scale below −1: diverging runs", transform=ax_p.transAxes, fontsize=MIN_PT)
    _log_ticks(ax_e)
    ax_p.set_ylabel("fitted L∞ order (seed median, min–max)")
    ax_e.set_ylabel("finest-level L∞ error (K)")
    for ax in (ax_p, ax_e):
        ax.set_xlabel("jitter E (fraction of dx)")
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
    handles, labels = ax_p.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=MIN_PT, frameon=False, ncol=4)
    return picture(fig)


VERDICT_STYLE = {"holds": ("#0072B2", "o", "#0072B2"), "inconclusive": ("#E69F00", "s", "white"),
                 "fails": ("#D55E00", "X", "#D55E00")}
"""Colour, marker and face of a family's verdict: blue filled circle, orange open square, vermillion cross."""
ORDER_RANGE = (-0.5, 3.5)


@drawn_in_pool
def order_summary_figure(rows: Sequence[tuple[str, Sequence[float], Sequence[tuple[float, float, float, str]]]]
                         ) -> Picture | None:
    """One row per (claim, family group, dimension): each family's fitted order with its CI
    (spread a little vertically so that they do not hide each other) and the row's thresholds as
    vertical bars; orders beyond ``ORDER_RANGE`` are drawn at its edge with an arrow."""
    if not rows:
        return None
    fig = _figure(0.5 + 0.17 * len(rows))
    ax = fig.subplots()
    lo_x, hi_x = ORDER_RANGE
    for i, (label, thresholds, points) in enumerate(rows):
        y = len(rows) - 1 - i
        if i % 2 == 0:
            ax.axhspan(y - 0.5, y + 0.5, color="0.95", zorder=0)
        for t in thresholds:
            ax.plot([t, t], [y - 0.42, y + 0.42], color="black", linewidth=1.6, zorder=2)
        k = len(points)
        for j, (order, lo, hi, verdict) in enumerate(points):
            if not np.isfinite(order):
                continue
            dy = 0.0 if k == 1 else 0.7 * (j / (k - 1) - 0.5)
            color, marker, face = VERDICT_STYLE.get(verdict, ("0.4", "o", "white"))
            if np.isfinite(lo) and np.isfinite(hi):
                ax.plot([max(lo, lo_x), min(hi, hi_x)], [y + dy] * 2, color=color, linewidth=1.0, zorder=3)
            shown = min(max(order, lo_x), hi_x)
            ax.plot([shown], [y + dy], marker=marker if shown == order else ("<" if order < lo_x else ">"),
                    color=color, markerfacecolor=face, markersize=4.5, linestyle="none", zorder=4)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([r[0] for r in rows][::-1], fontsize=MIN_PT + 0.5)
    ax.set_xlim(lo_x, hi_x)
    ax.set_ylim(-0.5, len(rows) - 0.5)
    ax.set_xlabel("fitted L∞ order with 95 % CI (vertical bar: the claim's threshold)", fontsize=MIN_PT + 1)
    ax.tick_params(axis="x", labelsize=MIN_PT + 1)
    ax.grid(True, axis="x", linewidth=0.3, color="0.8")
    return picture(fig)


@drawn_in_pool
def claim_evidence_figure(entries: Sequence[tuple[Family, str, str, str]], book: StyleBook,
                          per_row: int = 4) -> Picture | None:
    """Small multiples, one panel per deciding family: its L∞ error (filled, solid) and its second
    metric (open, dashed) against dx, log-log, with a slope-2 guide through its finest L∞ point;
    the panel title names the case and options, the fitted slope and the verdict. ``entries``:
    (family, record key of the second metric, title, slope text)."""
    panels = []
    for f, second, title, slope in entries:
        x1, y1 = _finite_positive(f.dx, f.linf)
        vals = getattr(f, second) if second in ("linf", "band_linf") else np.array(
            [np.nan if r.get(second) is None else float(r[second]) for r in f.records])
        x2, y2 = _finite_positive(f.dx, vals)
        if x1.size or x2.size:
            panels.append((f, title, slope, (x1, y1), (x2, y2)))
    if not panels:
        return None
    rows = math.ceil(len(panels) / per_row)
    cols = min(per_row, len(panels))
    fig = _figure(0.35 + 1.75 * rows, WIDTH if cols > 1 else WIDTH * 0.4)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax, (f, title, slope, (x1, y1), (x2, y2)) in zip(axes, panels):
        st = book.style(f)
        if x1.size:
            ax.loglog(x1, y1, color=st["color"], marker=st["marker"], linestyle="-", markersize=3.5, linewidth=1.2)
            guide = np.array([x1.min(), x1.max()])
            ax.loglog(guide, y1[np.argmin(x1)] * (guide / x1.min()) ** 2, color="0.5", linewidth=0.8,
                      linestyle=(0, (2, 2)))
        if x2.size:
            ax.loglog(x2, y2, color=st["color"], marker=st["marker"], markerfacecolor="white",
                      linestyle=(0, (4, 2)), markersize=3.5, linewidth=1.0)
        ax.set_title(f"{title}\n{slope}", fontsize=MIN_PT, loc="left")
        ax.tick_params(labelsize=MIN_PT, which="both")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="major", linewidth=0.3, color="0.85")
    fig.supxlabel("dx (m)", fontsize=MIN_PT + 1)
    fig.supylabel("error (K; front: m)", fontsize=MIN_PT + 1)
    return picture(fig)
