"""The paper's printed Tables 4-7, as data (Vaiuso et al., "Methods for Multi-objective Optimization
PID Controller for quadrotor UAVs", Section 3.3 "Discussion"; /work/shared/reference/paper.txt).

The text copy has no page numbers, so each table names its section and caption. The same numbers
are shipped in ``sim/assets/gains_and_bounds.json`` (``paper_results``; a test keeps the two
equal); Table 5's overhead column is only here. Keys are the paper's algorithm labels (upper case).
"""

from __future__ import annotations

TABLE4_SOURCE = "Table 4 (Section 3.3 Discussion): optimal costs per test case, lower is better"
TABLE4_BEST_COST: dict[int, dict[str, float]] = {
    1: {"GWO": 271.9, "PSO": 531.8, "GA": 420.8, "SAC": 1044.7, "TD3": 950.7, "BO": 389.6},
    2: {"GWO": 167.6, "PSO": 170.4, "GA": 177.5, "SAC": 196.6, "TD3": 218.2, "BO": 210.2},
    3: {"GWO": 159.1, "PSO": 162.9, "GA": 175.9, "SAC": 226.5, "TD3": 209.0, "BO": 183.1},
}
BASELINE_COST = 218.2
"""The manual gains' training cost (no turbulence), the paper's reference for Table 4."""

TABLE5_SOURCE = "Table 5 (Section 3.3, Computational overhead): average time per iteration"
TABLE5_SINGLE_SIMULATION_S = 15.0
TABLE5_SECONDS_PER_ITERATION: dict[str, float] = {
    "GWO": 17.04,
    "PSO": 17.37,
    "GA": 17.66,
    "SAC": 17.95,
    "TD3": 22.56,
    "BO": 34.39,
}
#: As printed. GWO..TD3 equal s_per_iteration / 15 s - 1; BO's 102.6 % does not (34.39 / 15 - 1 = 129.3 %).
TABLE5_OVERHEAD_PCT: dict[str, float] = {
    "GWO": 13.6,
    "PSO": 15.8,
    "GA": 17.7,
    "SAC": 19.6,
    "TD3": 50.4,
    "BO": 102.6,
}

TABLE6_SOURCE = (
    "Table 6 (Section 3.3, Performance analysis): cost decomposition on the unseen mission, "
    "manual baseline vs GWO-optimized (with turbulence)"
)
TABLE6_TERMS = ("total", "mission_time", "attitude_oscillation", "overshoot", "power", "noise")
TABLE6_BASELINE: dict[str, float] = {
    "total": 289.59,
    "mission_time": 64.62,
    "attitude_oscillation": 119.23,
    "overshoot": 35.34,
    "power": 34.52,
    "noise": 34.03,
}
TABLE6_OPTIMIZED: dict[str, float] = {
    "total": 165.93,
    "mission_time": 55.79,
    "attitude_oscillation": 26.47,
    "overshoot": 34.46,
    "power": 25.65,
    "noise": 21.79,
}

TABLE7_SOURCE = (
    "Table 7 (Section 3.3, Performance analysis): acoustic and energy indicators on the unseen "
    "mission (arithmetic means over time)"
)
#: (label, our key, paper key, unit of the change: "dB" difference or "%")
TABLE7_INDICATORS: tuple[tuple[str, str, str, str], ...] = (
    ("Avg SPL at receivers [dB]", "mean_spl_db", "avg_spl_receivers_db", "dB"),
    ("Avg source SWL [dB]", "mean_swl_db", "avg_source_swl_db", "dB"),
    ("Avg electrical power [W]", "mean_power_w", "avg_power_w", "%"),
)
TABLE7_BASELINE: dict[str, float] = {
    "avg_spl_receivers_db": 46.11,
    "avg_source_swl_db": 86.94,
    "avg_power_w": 426.57,
}
TABLE7_OPTIMIZED: dict[str, float] = {
    "avg_spl_receivers_db": 41.95,
    "avg_source_swl_db": 82.89,
    "avg_power_w": 363.62,
}
