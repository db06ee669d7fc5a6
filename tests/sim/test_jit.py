"""Numba's disk cache (sim._jit): a cached kernel never outlives an edit of a function it calls.

Numba keys a cached function on its own source file only; the machine code of the functions
it calls is inside it. These tests edit a copy of the package the way a developer would and
fly the real kernel in fresh processes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: One short hover with the manual gains; prints the cost and how often run_batch came from the cache.
_FLY = """
import json
import numpy as np
from sim import _kernel
from sim.engine import evaluate
from sim.gains import named_gains
from sim.missions import Mission
from sim.params import Scenario
import dataclasses
m = Mission.from_waypoints([{"x": 1.0, "y": 1.0, "z": 10.0}], name="hover")
sc = Scenario.default(m)
sc = sc.replace(sim=dataclasses.replace(sc.sim, end_radius_m=0.0, horizon_s=2.0))
ev = evaluate(named_gains("manual")[None], sc, [0])[0]
hits = sum(_kernel.run_batch.stats.cache_hits.values())
print(json.dumps({"cost": ev.cost.hex(), "hits": hits}))
"""


def _copy_tree(dest: Path) -> None:
    """The first-party packages the simulator imports, without any compiled cache."""
    for pkg in ("sim", "hushtune"):
        shutil.copytree(ROOT / pkg, dest / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


def _fly(tree: Path, cache_dir: Path | None = None) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = str(tree)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run([sys.executable, "-c", _FLY], cwd=tree, env=env, capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path.name}: the edit's anchor moved"
    path.write_text(text.replace(old, new))


@pytest.mark.slow
@pytest.mark.parametrize("cache", ["in_tree", "NUMBA_CACHE_DIR"])
def test_editing_a_helper_in_another_module_recompiles_the_cached_kernel(tmp_path: Path, cache: str) -> None:
    """sim/interp.py (a module the kernel calls, not the kernel's own file) gets a 1 % thrust and
    SWL scale: the next process must fly the edited physics, not the machine code cached before."""
    tree = tmp_path / "tree"
    _copy_tree(tree)
    cache_dir = tmp_path / "numba-cache" if cache == "NUMBA_CACHE_DIR" else None
    first = _fly(tree, cache_dir)
    again = _fly(tree, cache_dir)
    assert again["hits"] and again["cost"] == first["cost"]  # the cache is really used

    _edit(tree / "sim" / "interp.py",
          "    return bilinear_at(values, clamp_index(x / x_step, nx), clamp_index(y / y_step, ny))\n",
          "    return 1.01 * bilinear_at(values, clamp_index(x / x_step, nx), clamp_index(y / y_step, ny))\n")
    edited = _fly(tree, cache_dir)
    fresh = _fly(tree, tmp_path / "fresh-cache")  # the same sources compiled from nothing
    assert edited["cost"] != first["cost"]
    assert edited["cost"] == fresh["cost"]
    assert _fly(tree, cache_dir)["hits"]  # and the recompiled kernel is cached again
