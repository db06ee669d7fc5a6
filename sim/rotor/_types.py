"""Type aliases shared by the rotor models."""

from __future__ import annotations

import numpy as np

Operand = np.ndarray | float
"""An RPM or V_inf input: a float or an array (broadcast against the other)."""

Forces = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(T [N], Q [N m], P [W]) of the broadcast input shape."""
