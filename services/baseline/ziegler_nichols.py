"""Automated Ziegler-Nichols baseline run on the simulator (paper Section 3.1).

The paper's manual procedure, made mechanical. For each loop under test:

1. Set Ki = Kd = 0 for that loop and fly a short step experiment (`EXPERIMENTS`:
   a hover-to-altitude step for ``alt``/``vsp``, a small horizontal hop for
   ``pos``/``hsp``/``att``) with `sim.engine.simulate_trace`, the mission made to
   run for a fixed time (end radius ~0, so the vehicle keeps holding the target).
2. Decide from the response whether the loop oscillates without decaying
   (`analyse_oscillation`): the loop's signal in the late window is detrended, cut
   into half-cycles at its zero crossings, and the per-cycle ratio of successive
   peak amplitudes is fitted; "sustained" means ratio >= 1 - ``decay_tolerance``
   (or the flight aborted, i.e. diverged).
3. Bracket the ultimate gain by doubling / halving Kp from the manual value, then
   bisect (geometrically) between the largest decaying and the smallest sustained
   Kp. K_u is the smallest sustained Kp found; T_u is the oscillation period at K_u.
4. Apply the classic rule: Kp = 0.6 K_u, Ti = T_u / 2 (Ki = Kp / Ti), Td = T_u / 8
   (Kd = Kp Td).

Loops are tuned inner to outer (``att``, ``vsp``, then ``hsp``, ``alt``, then
``pos``). While a loop is tested, the loops already tuned use their new gains
(that is why the order is inner to outer) and the others keep the manual gains
(``hold="manual"`` keeps every other loop at the manual gains instead).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Index of each loop's Kp in the 15-gain vector (order pos, alt, att, hsp, vsp).
LOOP_OFFSET = {"pos": 0, "alt": 3, "att": 6, "hsp": 9, "vsp": 12}
ORDER = ("att", "vsp", "hsp", "alt", "pos")


@dataclass(frozen=True)
class Experiment:
    """A step experiment: start hovering at ``start``, one waypoint, ``horizon_s`` of flight.

    Attributes:
        start, target: positions [m] (z up).
        horizon_s: flight time [s].
        signal: which trace column the loop acts on: ``x``, ``z``, ``vx``, ``vz`` or ``pitch``.
        window_s: (start, end) of the analysis window [s].
    """

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    horizon_s: float
    signal: str
    window_s: tuple[float, float]


EXPERIMENTS: dict[str, Experiment] = {
    "att": Experiment((0.0, 0.0, 10.0), (1.0, 0.0, 10.0), 8.0, "pitch", (2.0, 8.0)),
    "vsp": Experiment((0.0, 0.0, 10.0), (0.0, 0.0, 12.0), 15.0, "vz", (3.0, 15.0)),
    "hsp": Experiment((0.0, 0.0, 10.0), (3.0, 0.0, 10.0), 30.0, "vx", (6.0, 30.0)),
    "alt": Experiment((0.0, 0.0, 10.0), (0.0, 0.0, 12.0), 30.0, "z", (6.0, 30.0)),
    "pos": Experiment((0.0, 0.0, 10.0), (3.0, 0.0, 10.0), 60.0, "x", (10.0, 60.0)),
}


@dataclass(frozen=True)
class Oscillation:
    """What `analyse_oscillation` saw.

    Attributes:
        sustained: True if the oscillation does not decay (or the flight aborted).
        ratio: fitted ratio of successive peak amplitudes per cycle (nan without oscillation).
        period_s: mean oscillation period [s] (nan without oscillation).
        amplitude: largest peak of the detrended signal in the window (signal units).
        cycles: number of full cycles in the window.
        aborted: the abort reason of the flight, if any.
    """

    sustained: bool
    ratio: float
    period_s: float
    amplitude: float
    cycles: float
    aborted: str | None = None


def analyse_oscillation(t: np.ndarray, y: np.ndarray, window: tuple[float, float],
                        decay_tolerance: float = 0.05, floor: float = 1e-4,
                        min_half_cycles: int = 6) -> Oscillation:
    """Classify a response as decaying or sustained from its peak amplitude ratio.

    Args:
        t: times [s], y: the loop's signal (same length).
        window: (t0, t1) analysis window [s].
        decay_tolerance: sustained if the per-cycle amplitude ratio >= 1 - tolerance.
        floor: peaks below this (signal units) count as no oscillation.
        min_half_cycles: fewer zero crossings than this count as no oscillation.

    Returns:
        The `Oscillation`; a response without enough cycles above the floor is not sustained.
    """
    sel = (t >= window[0]) & (t <= window[1])
    ts, ys = t[sel], y[sel]
    if ts.size < 8:
        return Oscillation(False, math.nan, math.nan, 0.0, 0.0)
    e = ys - np.polyval(np.polyfit(ts, ys, 1), ts)  # remove offset and slow drift
    sign = np.signbit(e)
    cross = np.flatnonzero(sign[1:] != sign[:-1]) + 1
    amp = float(np.abs(e).max())
    if cross.size < min_half_cycles + 1 or amp < floor:
        return Oscillation(False, math.nan, math.nan, amp, cross.size / 2.0)
    peaks = np.array([np.abs(e[a:b]).max() for a, b in itertools.pairwise(cross)])
    keep = peaks > floor
    if keep.sum() < min_half_cycles:
        return Oscillation(False, math.nan, math.nan, amp, cross.size / 2.0)
    k = np.flatnonzero(keep)
    slope = np.polyfit(k.astype(float), np.log(peaks[k]), 1)[0]   # log amplitude per half-cycle
    ratio = float(np.exp(2.0 * slope))                              # per full cycle
    half = np.diff(ts[cross])[k]          # durations of the half-cycles above the floor
    period = float(2.0 * np.median(half))
    return Oscillation(ratio >= 1.0 - decay_tolerance, ratio, period, amp, (cross.size - 1) / 2.0)


@dataclass
class LoopResult:
    """Ultimate gain and period of one loop and the gains the rule gives."""

    loop: str
    K_u: float
    T_u: float
    amplitude_ratio: float
    gains: tuple[float, float, float]
    simulations: int
    history: list[dict[str, Any]] = field(default_factory=list)


def _scenario(exp: Experiment, physics: str = "paper") -> Any:
    from sim.missions import Mission
    from sim.params import Scenario

    mission = Mission.from_waypoints([list(exp.target)], name="zn_step", start=exp.start)
    sc = Scenario.default(mission=mission, physics=physics)
    # run for the whole horizon: the "end" radius is never met, the vehicle keeps holding the target
    return sc.replace(sim=dataclasses.replace(sc.sim, horizon_s=exp.horizon_s, end_radius_m=1e-9))


def _signal(trace: Any, name: str) -> np.ndarray:
    cols = {"x": (trace.position, 0), "z": (trace.position, 2), "vx": (trace.velocity, 0),
            "vz": (trace.velocity, 2), "pitch": (trace.euler, 1)}
    arr, i = cols[name]
    return arr[:, i]


def probe(gains: np.ndarray, loop: str, kp: float, decay_tolerance: float = 0.05,
          physics: str = "paper") -> Oscillation:
    """Fly `EXPERIMENTS[loop]` with that loop at (kp, 0, 0) under ``physics``; analyse its signal."""
    from sim.engine import simulate_trace

    exp = EXPERIMENTS[loop]
    g = np.array(gains, dtype=np.float64)
    i = LOOP_OFFSET[loop]
    g[i:i + 3] = (kp, 0.0, 0.0)
    tr = simulate_trace(g, _scenario(exp, physics), 0)
    abort = tr.evaluation.abort_reason
    osc = analyse_oscillation(tr.t, _signal(tr, exp.signal), exp.window_s, decay_tolerance)
    if abort is not None:
        return dataclasses.replace(osc, sustained=True, aborted=abort)
    if tr.t.size and tr.t[-1] < exp.window_s[1] - 0.5:  # ended early without an abort: treat as unstable
        return dataclasses.replace(osc, sustained=True, aborted="ended_early")
    return osc


def ultimate_gain(gains: np.ndarray, loop: str, bisections: int = 10, decay_tolerance: float = 0.05,
                  max_doublings: int = 16, physics: str = "paper") -> LoopResult:
    """K_u and T_u of one loop by bracketing and geometric bisection on Kp.

    Raises:
        RuntimeError: no bracket (the loop never oscillates, or oscillates at every gain tried).
    """
    k0 = max(float(gains[LOOP_OFFSET[loop]]), 1e-3)
    hist: list[dict[str, Any]] = []

    def test(kp: float) -> Oscillation:
        o = probe(gains, loop, kp, decay_tolerance, physics)
        hist.append({"kp": kp, "sustained": o.sustained, "ratio": o.ratio, "period_s": o.period_s,
                     "aborted": o.aborted})
        return o

    o0 = test(k0)
    lo, hi, o_hi = (None, k0, o0) if o0.sustained else (k0, None, None)
    k = k0
    for _ in range(max_doublings):
        if lo is not None and hi is not None:
            break
        k = k / 2.0 if lo is None else k * 2.0
        o = test(k)
        if o.sustained:
            hi, o_hi = k, o
        else:
            lo = k
    if lo is None or hi is None:
        tried = [h["kp"] for h in hist]
        raise RuntimeError(f"ziegler-nichols: no stable/oscillating bracket for loop {loop!r} "
                           f"(tried Kp from {min(tried):.3g} to {max(tried):.3g})")
    for _ in range(bisections):
        mid = math.sqrt(lo * hi)
        o = test(mid)
        if o.sustained:
            hi, o_hi = mid, o
        else:
            lo = mid
    assert o_hi is not None
    period = o_hi.period_s
    if not math.isfinite(period):
        # K_u run aborted before the window: take the period from the closest analysable sustained run
        ok = [h for h in hist if h["sustained"] and math.isfinite(h["period_s"])]
        period = min(ok, key=lambda h: h["kp"])["period_s"] if ok else math.nan
    kp = 0.6 * hi
    ki = kp / (period / 2.0) if math.isfinite(period) else 0.0
    kd = kp * period / 8.0 if math.isfinite(period) else 0.0
    return LoopResult(loop, hi, period, o_hi.ratio, (kp, ki, kd), len(hist), hist)


@dataclass
class ZieglerNicholsResult:
    """The automated baseline: the 15 gains, per-loop K_u / T_u, and the costs."""

    gains: np.ndarray
    loops: dict[str, LoopResult]
    hold: str

    def to_dict(self) -> dict[str, Any]:
        from sim.gains import GAIN_NAMES

        return {
            "gains": {n: float(v) for n, v in zip(GAIN_NAMES, self.gains, strict=True)},
            "gain_vector": [float(v) for v in self.gains],
            "loops": {k: {"K_u": r.K_u, "T_u_s": r.T_u, "amplitude_ratio": r.amplitude_ratio,
                          "kp": r.gains[0], "ki": r.gains[1], "kd": r.gains[2], "simulations": r.simulations}
                      for k, r in self.loops.items()},
            "hold": self.hold,
        }


def ziegler_nichols(hold: str = "tuned", bisections: int = 10, decay_tolerance: float = 0.05,
                    order: tuple[str, ...] = ORDER, physics: str = "paper") -> ZieglerNicholsResult:
    """Run the whole procedure from the manual gains.

    Args:
        hold: ``"tuned"`` (loops already tuned use their new gains) or ``"manual"``.
        bisections: bisection steps per loop (each halves the log-bracket).
        decay_tolerance: see `analyse_oscillation`.
        order: loops, inner to outer.
        physics: the physics preset the step experiments fly (``"paper"`` or ``"realistic"``).

    Raises:
        ValueError: bad ``hold`` or loop name. RuntimeError: a loop without a bracket.
    """
    from sim.gains import named_gains

    if hold not in ("tuned", "manual"):
        raise ValueError(f"hold must be 'tuned' or 'manual', got {hold!r}")
    bad = [lp for lp in order if lp not in LOOP_OFFSET]
    if bad:
        raise ValueError(f"order: unknown loop(s) {bad}; loops are {list(LOOP_OFFSET)}")
    manual = named_gains("manual")
    current = manual.copy()
    out = manual.copy()
    loops: dict[str, LoopResult] = {}
    for loop in order:
        res = ultimate_gain(current if hold == "tuned" else manual, loop, bisections, decay_tolerance,
                            physics=physics)
        loops[loop] = res
        i = LOOP_OFFSET[loop]
        out[i:i + 3] = res.gains
        if hold == "tuned":
            current[i:i + 3] = res.gains
    return ZieglerNicholsResult(out, loops, hold)
