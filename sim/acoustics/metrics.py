"""Regression metrics of the emission models, as the paper reports them (Table 2).

All are taken over every (sample, band) entry of the levels in dB.
"""

from __future__ import annotations

import numpy as np


def smape_pct(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Symmetric mean absolute percentage error, 100 mean(2|y - p| / (|y| + |p|)) [%]."""
    y, p = np.asarray(y_true, float), np.asarray(y_pred, float)
    return float(100.0 * np.mean(2.0 * np.abs(y - p) / (np.abs(y) + np.abs(p))))


def rmse(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Root mean square error [dB]."""
    return float(np.sqrt(np.mean((np.asarray(y_true, float) - np.asarray(y_pred, float)) ** 2)))


def mae(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean absolute error [dB]."""
    return float(np.mean(np.abs(np.asarray(y_true, float) - np.asarray(y_pred, float))))


def all_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float]:
    """``{"smape_pct", "rmse_db", "mae_db"}`` of a prediction."""
    return {"smape_pct": smape_pct(y_true, y_pred), "rmse_db": rmse(y_true, y_pred),
            "mae_db": mae(y_true, y_pred)}
