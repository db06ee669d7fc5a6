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


def _fly(tree: Path) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = str(tree)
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
def test_editing_a_helper_in_another_module_recompiles_the_cached_kernel(tmp_path: Path) -> None:
    """sim/interp.py (a module the kernel calls, not the kernel's own file) gets a 1 % thrust and
    SWL scale: the next process must fly the edited physics, not the machine code cached before.

    The in-tree cache only (the default; ``NUMBA_CACHE_DIR`` shares the same stamp, pinned by
    ``test_the_kernel_cache_carries_the_tree_stamp``): each variant costs two full compiles.
    """
    tree = tmp_path / "tree"
    _copy_tree(tree)
    first = _fly(tree)
    again = _fly(tree)
    assert again["hits"] and again["cost"] == first["cost"]  # the cache is really used

    _edit(tree / "sim" / "interp.py",
          "    return bilinear_at(values, clamp_index(x / x_step, nx), clamp_index(y / y_step, ny))\n",
          "    return 1.01 * bilinear_at(values, clamp_index(x / x_step, nx), clamp_index(y / y_step, ny))\n")
    edited = _fly(tree)
    assert not edited["hits"]  # compiled from the edited sources, not loaded
    assert edited["cost"] != first["cost"]
    assert _fly(tree)["hits"]  # and the recompiled kernel is cached again


def test_every_kernel_of_sim_uses_the_tree_keyed_decorator() -> None:
    """A bare numba.njit would be keyed on its own file again (the stale-kernel bug)."""
    offenders = []
    for path in sorted((ROOT / "sim").rglob("*.py")):
        if path.name == "_jit.py":
            continue
        text = path.read_text()
        for bare in ("nb.njit", "numba.njit", "nb.jit", "numba.jit", "from numba import"):
            if bare in text:
                offenders.append(f"{path.relative_to(ROOT)}: {bare}")
    assert not offenders


def test_the_digest_covers_new_and_nested_modules(tmp_path: Path) -> None:
    from sim._jit import source_roots, tree_digest

    _copy_tree(tmp_path)
    roots = (tmp_path / "sim", tmp_path / "hushtune")
    before = tree_digest(roots)
    assert tree_digest(roots) == before
    (tmp_path / "sim" / "helpers_new.py").write_text("X = 1\n")
    added = tree_digest(roots)
    assert added != before
    for nested in (tmp_path / "sim" / "rotor" / "table.py", tmp_path / "hushtune" / "names.py"):
        nested.write_text(nested.read_text() + "#")
        assert tree_digest(roots) not in (before, added)
        added = tree_digest(roots)
    assert [r.name for r in source_roots()] == ["sim", "hushtune"]


def test_the_kernel_cache_carries_the_tree_stamp() -> None:
    """Pins the numba internals the stamp rides on (a numba upgrade that moves them fails here)."""
    from sim import _jit, _kernel

    cache = _kernel.run_batch._cache
    assert isinstance(cache, _jit._TreeCache)
    assert cache._impl.locator.get_source_stamp()[1] == _jit.source_digest()
