"""The report's figures (paper Figures 5-12 analogues) as PNG bytes, from plain data.

Pure: every function takes arrays and labels, draws with matplotlib's Agg canvas (no pyplot, no
display, no global state) and returns the PNG file's bytes. Nothing here reads a database or flies.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")  # a report is written by a CLI process: never a display

import itertools

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 110
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")


@dataclass(frozen=True)
class Series:
    """One curve: ``label``, x and y."""

    label: str
    x: Sequence[float]
    y: Sequence[float]


@dataclass(frozen=True)
class Panel:
    """One convergence panel: its curves, axis labels and an optional horizontal reference."""

    title: str
    xlabel: str
    series: list[Series]
    ylabel: str = "best cost so far (Eq. 17, -)"
    reference: float | None = None
    reference_label: str = "baseline"


@dataclass(frozen=True)
class FlightData:
    """What the flight figures draw of one flight (``sim.engine.Trace`` fields + the noise map)."""

    label: str
    t: np.ndarray
    position: np.ndarray
    euler: np.ndarray
    power: np.ndarray
    swl_db: np.ndarray
    spl_dba: np.ndarray
    map_x: np.ndarray
    map_y: np.ndarray
    leq_dba: np.ndarray
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)  # constrained layout already fits the labels in
    return buf.getvalue()


MAX_POINTS = 2400
"""Points drawn of a long time series (a 60 s flight logs tens of thousands of steps)."""


def thin(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """A long series reduced to the min and max of each of ``max_points / 2`` bins, in time order.

    Keeps the envelope of fast oscillations (what Figures 10-12 compare) while drawing a few
    thousand points instead of every control step; short series are returned as they are.
    """
    n = len(t)
    if n <= max_points:
        return np.asarray(t), np.asarray(y)
    bins = max_points // 2
    edges = np.linspace(0, n, bins + 1).astype(int)
    tt, yy = [], []
    for lo, hi in itertools.pairwise(edges):
        seg = y[lo:hi]
        finite = np.isfinite(seg)
        if not finite.any():
            tt += [t[lo]]
            yy += [np.nan]
            continue
        i_min = lo + int(np.nanargmin(seg))
        i_max = lo + int(np.nanargmax(seg))
        for i in sorted((i_min, i_max)):
            tt.append(t[i])
            yy.append(y[i])
    return np.asarray(tt), np.asarray(yy)


def _line(ax: object, t: np.ndarray, y: np.ndarray, **kw: object) -> None:
    ax.plot(*thin(t, y), **kw)  # type: ignore[attr-defined]


def _color(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def convergence(panels: Sequence[Panel]) -> bytes:
    """Best cost so far against evaluations / active wall time (Figures 5-7, left), one panel each."""
    fig = Figure(figsize=(5.2 * len(panels), 3.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, panel in zip(axes, panels, strict=True):
        ys: list[float] = []
        for i, s in enumerate(panel.series):
            if len(s.x):
                ax.plot(s.x, s.y, drawstyle="steps-post", color=_color(i), label=s.label, lw=1.6)
                ys.extend(float(v) for v in s.y)
        if panel.reference is not None and math.isfinite(panel.reference):
            ax.axhline(panel.reference, color="0.4", ls="--", lw=1, label=panel.reference_label)
            ys.append(panel.reference)
        positive = [v for v in ys if v > 0]
        if positive and max(positive) / min(positive) > 20:
            ax.set_yscale("log")
        ax.set_title(panel.title)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    return _png(fig)


def best_costs(labels: Sequence[str], costs: Sequence[float | None], title: str) -> bytes:
    """Best cost at the budget limit per study (Figures 5-7, right)."""
    fig = Figure(figsize=(max(4.0, 0.8 * len(labels) + 2), 3.6), layout="constrained")
    ax = fig.subplots()
    vals = [c if c is not None else 0.0 for c in costs]
    bars = ax.bar(range(len(labels)), vals, color=[_color(i) for i in range(len(labels))])
    for b, c in zip(bars, costs, strict=True):
        ax.annotate(
            "-" if c is None else f"{c:.4g}",
            (b.get_x() + b.get_width() / 2, b.get_height()),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_ylabel("best cost (Eq. 17, -)")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    return _png(fig)


def decomposition(
    terms: Sequence[str],
    best: Sequence[float | None],
    baseline: Sequence[float | None],
    best_label: str = "best",
    baseline_label: str = "baseline",
) -> bytes:
    """The weighted Eq. 17 terms of the best beside the baseline (paper Table 6 as bars)."""
    fig = Figure(figsize=(7.5, 0.42 * len(terms) + 1.4), layout="constrained")
    ax = fig.subplots()
    y = np.arange(len(terms))
    b = [v if v is not None else 0.0 for v in best]
    r = [v if v is not None else 0.0 for v in baseline]
    ax.barh(y + 0.2, r, height=0.4, color="0.6", label=baseline_label)
    ax.barh(y - 0.2, b, height=0.4, color=_color(0), label=best_label)
    for yi, bv, rv in zip(y, best, baseline, strict=True):
        if bv is not None and rv:
            ax.annotate(
                f"{100.0 * (bv - rv) / abs(rv):+.1f} %",
                (max(bv, rv), yi),
                xytext=(4, 0),
                textcoords="offset points",
                va="center",
                fontsize=8,
            )
    ax.set_yticks(y, list(terms))
    ax.invert_yaxis()
    ax.set_xlabel("weighted cost term (Eq. 17, -)")
    ax.set_title("Cost decomposition: best vs baseline")
    ax.grid(axis="x", alpha=0.3)
    ax.margins(x=0.15)
    ax.legend(fontsize=8, loc="lower right")
    return _png(fig)


def gains(names: Sequence[str], sets: Sequence[tuple[str, Sequence[float]]]) -> bytes:
    """The 15 gains of each set as grouped bars on a symmetric-log axis (they span 0 to ~1e2)."""
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(names))
    width = 0.8 / max(1, len(sets))
    for i, (label, values) in enumerate(sets):
        ax.bar(x - 0.4 + width * (i + 0.5), values, width=width, color=_color(i), label=label)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xticks(x, list(names), rotation=45, ha="right")
    ax.set_ylabel("gain value (symlog; loop units)")
    ax.set_title("PID gains")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


def _flight_axes(n_rows: int, n_cols: int = 1, height: float = 2.2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(9, height * n_rows + 0.6), layout="constrained")
    return fig, fig.subplots(n_rows, n_cols, squeeze=False, sharex=n_cols == 1)


def trajectory(flights: Sequence[FlightData]) -> bytes:
    """Position against time and the top view, waypoints marked (Figure 9)."""
    fig = Figure(figsize=(11, 6.4), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(1.5, 1))
    axes = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    top = fig.add_subplot(grid[:, 1])
    wps = flights[0].waypoints if flights else np.zeros((0, 3))
    for k, (ax, name) in enumerate(zip(axes, ("x", "y", "z"), strict=True)):
        for i, f in enumerate(flights):
            _line(ax, f.t, f.position[:, k], color=_color(i), lw=1.3, label=f.label)
        for w in wps:
            ax.axhline(w[k], color="0.75", lw=0.6, ls=":")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("Position against time (dotted: waypoint coordinates)")
    axes[0].legend(fontsize=8, loc="best")
    for i, f in enumerate(flights):
        top.plot(f.position[:, 0], f.position[:, 1], color=_color(i), lw=1.3, label=f.label)
    if len(wps):
        top.plot(wps[:, 0], wps[:, 1], "k--", lw=0.7, marker="o", ms=5, mfc="none", label="waypoints")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("Top view")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(alpha=0.3)
    top.legend(fontsize=8)
    return _png(fig)


def attitude(flights: Sequence[FlightData]) -> bytes:
    """Roll, pitch and yaw against time (Figure 10)."""
    fig, axes = _flight_axes(3)
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[k, 0]
        for i, f in enumerate(flights):
            _line(ax, f.t, np.degrees(f.euler[:, k]), color=_color(i), lw=0.9, alpha=0.8, label=f.label)
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("Attitude")
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    return _png(fig)


def power(flights: Sequence[FlightData]) -> bytes:
    """Electrical power demand against time, mean in the legend (Figure 12)."""
    fig, axes = _flight_axes(1, height=3.2)
    ax = axes[0, 0]
    for i, f in enumerate(flights):
        _line(
            ax,
            f.t,
            f.power,
            color=_color(i),
            lw=0.9,
            alpha=0.8,
            label=f"{f.label} (mean {np.mean(f.power):.0f} W)",
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("power [W]")
    ax.set_title("Electrical power demand")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


def acoustics(flights: Sequence[FlightData]) -> bytes:
    """Source SWL and receiver-averaged SPL against time (Figure 11)."""
    fig, axes = _flight_axes(2, height=2.8)
    for i, f in enumerate(flights):
        swl = f"{f.label} (mean {np.mean(f.swl_db):.1f} dB)"
        _line(axes[0, 0], f.t, f.swl_db, color=_color(i), lw=0.8, alpha=0.7, label=swl)
        ok = np.isfinite(f.spl_dba)
        mean = float(np.mean(f.spl_dba[ok])) if ok.any() else math.nan
        _line(
            axes[1, 0],
            f.t,
            f.spl_dba,
            color=_color(i),
            lw=0.8,
            alpha=0.7,
            label=f"{f.label} (mean {mean:.1f} dBA)",
        )
    axes[0, 0].set_ylabel("source SWL [dB]")
    axes[0, 0].set_title("Sound power level at the source")
    axes[1, 0].set_ylabel("mean SPL at receivers [dBA]")
    axes[1, 0].set_title("Sound pressure level averaged over the ground cells in range")
    axes[1, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _png(fig)


def noise_maps(flights: Sequence[FlightData]) -> bytes:
    """Ground Leq maps [dBA] of each flight on one colour scale, then the last minus the first."""
    n = len(flights)
    diff = n >= 2
    fig = Figure(figsize=(4.2 * (n + diff) + 0.8, 4.2), layout="constrained")
    axes = fig.subplots(1, n + diff, squeeze=False)[0]
    levels = [f.leq_dba[np.isfinite(f.leq_dba)] for f in flights]
    finite = np.concatenate(levels) if levels else np.zeros(0)
    vmin, vmax = (float(np.min(finite)), float(np.max(finite))) if finite.size else (0.0, 1.0)
    image = None
    for ax, f in zip(axes, flights, strict=False):
        extent = _extent(f)
        image = ax.imshow(f.leq_dba.T, origin="lower", extent=extent, cmap="viridis", vmin=vmin, vmax=vmax)
        ax.plot(f.position[:, 0], f.position[:, 1], color="w", lw=0.7, alpha=0.8)
        ax.set_title(f"{f.label}: Leq", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    if image is not None:
        fig.colorbar(image, ax=list(axes[:n]), label="Leq [dBA]", shrink=0.85)
    if diff:
        d = flights[-1].leq_dba - flights[0].leq_dba
        # at least 0.5 dB either way, so identical maps read as "no difference" rather than noise
        lim = max(0.5, float(np.nanmax(np.abs(d))) if np.isfinite(d).any() else 0.0)
        ax = axes[-1]
        im = ax.imshow(d.T, origin="lower", extent=_extent(flights[0]), cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_title(f"{flights[-1].label} - {flights[0].label}", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(im, ax=ax, label="difference [dB]", shrink=0.85)
    return _png(fig)


def _extent(f: FlightData) -> tuple[float, float, float, float]:
    """Image extent from cell centroids (cells assumed square and even)."""
    cell = float(f.map_x[1] - f.map_x[0]) if len(f.map_x) > 1 else 1.0
    return (
        float(f.map_x[0] - cell / 2),
        float(f.map_x[-1] + cell / 2),
        float(f.map_y[0] - cell / 2),
        float(f.map_y[-1] + cell / 2),
    )
