"""Compile (or load) the simulator's numba kernels once: ``python -m sim.compile``.

The first use of the simulator after an install or a source edit compiles its kernels
(about a minute); later processes load the machine code from numba's disk cache
(``sim._jit``). ``make setup`` runs this module so the compile happens there, with a word,
instead of inside the first study. Commands that are about to simulate call
:func:`announce_compile`, which prints the same word when the cache is cold.

"Cold" is decided without importing numba (the check runs in the command's own process
before anything else): a kernel is warm when numba's index file for it, in any of the
places ``sim._jit`` caches to, carries today's source digest and numba version.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import sys
import time
from collections.abc import Iterable, Sequence
from hashlib import sha1
from pathlib import Path
from typing import TextIO

from sim._digest import source_digest

MESSAGE = "compiling the simulator, once, about a minute"

_SIM = Path(__file__).resolve().parent

#: The kernels every study flies: (source file under sim/, function name).
STUDY_KERNELS: tuple[tuple[str, str], ...] = (
    ("_kernel.py", "run_batch"),
    ("rotor/surrogate.py", "surrogate_kernel"),
)
#: Everything :func:`compile_all` compiles: a study, a flight's trace and noise map, the BEMT rotor.
ALL_KERNELS: tuple[tuple[str, str], ...] = (
    *STUDY_KERNELS,
    ("acoustics/noise_map.py", "_map_kernel"),
    ("rotor/_bemt_kernel.py", "bemt_forces_kernel"),
)


def _cache_dirs(source: Path) -> list[Path]:
    """Where numba may keep the cache of a function in ``source`` (``sim._jit``'s locators)."""
    folder = source.parent
    # numba.core.caching._CacheLocator.get_suitable_cache_subpath
    sub = f"{folder.name}_{sha1(str(folder).encode()).hexdigest()}"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return [Path(os.environ["NUMBA_CACHE_DIR"]) / sub]  # then numba looks nowhere else
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return [folder / "__pycache__", Path(xdg) / "numba" / sub]


def _indexes(source: Path, name: str) -> Iterable[Path]:
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}"
    for folder in _cache_dirs(source):
        if folder.is_dir():
            yield from folder.glob(f"{source.stem}.{name}-*.{tag}.nbi")


def is_warm(kernels: Sequence[tuple[str, str]] = STUDY_KERNELS) -> bool:
    """True when every kernel in ``kernels`` has a cached index for today's sources and numba.

    A heuristic on numba's file layout (an index pickles the numba version, then the source
    stamp, which ``sim._jit`` extends with the tree digest): it can only err towards "cold",
    which costs a needless message, never a wrong result.
    """
    digest = source_digest().encode()
    try:
        version = importlib.metadata.version("numba").encode()
    except importlib.metadata.PackageNotFoundError:
        return False
    for file, name in kernels:
        found = False
        for index in _indexes(_SIM / file, name):
            try:
                data = index.read_bytes()
            except OSError:
                continue
            if digest in data and version in data[:64]:
                found = True
                break
        if not found:
            return False
    return True


def announce_compile(
    kernels: Sequence[tuple[str, str]] = STUDY_KERNELS, stream: TextIO | None = None
) -> bool:
    """Print :data:`MESSAGE` on ``stream`` (stderr) if ``kernels`` must be compiled; True if so."""
    if os.environ.get("NUMBA_DISABLE_JIT") == "1" or is_warm(kernels):
        return False
    print(MESSAGE, file=stream or sys.stderr, flush=True)
    return True


def fly_hover() -> None:
    """Fly one short hover per physics preset: compiles (or loads) every kernel a study evaluation runs.

    One ``run_batch`` serves both presets (the realistic one is a branch of the same kernel), so
    the paper hover compiles the realistic code path too; the realistic hover checks it runs.
    """
    import numpy as np

    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.missions import Mission
    from sim.params import Scenario

    hover = Mission.from_waypoints([{"x": 0.0, "y": 0.0, "z": 2.0}])
    for physics in ("paper", "realistic"):
        scen = Scenario.default(hover, physics=physics)
        evaluate(named_gains("manual")[None, :], scen, np.zeros(1, dtype=np.int64))


def compile_all() -> None:
    """Compile (or load) :data:`ALL_KERNELS`: a study, a logged flight with its noise map, the BEMT rotor."""
    import numpy as np

    from sim.acoustics.noise_map import ground_noise_map
    from sim.engine import simulate_trace
    from sim.gains import named_gains
    from sim.missions import Mission
    from sim.params import Scenario
    from sim.rotor.model import load_rotor_model

    fly_hover()
    scen = Scenario.default().replace(mission=Mission.from_waypoints([{"x": 0.0, "y": 0.0, "z": 2.0}]))
    ground_noise_map(simulate_trace(named_gains("manual"), scen, 0), scen.noise)
    load_rotor_model("bemt").forces(np.array([2000.0]), np.array([0.0]))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sim.compile [--check]``: compile when cold (saying so); ``--check``: exit 1 if cold."""
    parser = argparse.ArgumentParser(prog="python -m sim.compile", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report: exit 0 if warm, 1 if cold")
    args = parser.parse_args(argv)
    warm = is_warm(ALL_KERNELS)
    if args.check:
        print("warm" if warm else "cold")
        return 0 if warm else 1
    if warm:
        return 0
    print(MESSAGE, file=sys.stderr, flush=True)
    start = time.perf_counter()
    compile_all()
    print(f"simulator compiled in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
