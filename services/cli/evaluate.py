"""``hushtune evaluate``: fly one gain set on one mission and print the cost decomposition.

Examples::

    hushtune evaluate --gains manual --mission training_composite
    hushtune evaluate --gains "[0.7,0.01,0.09, 0.7,0,0.1, 20,1,0.01, 1,0.01,0.01, 150,10,1]" --json
    hushtune evaluate --gains best.json --mission my_mission.json --turbulence --seed 3
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from services.cli import CliError

_INDICATORS = (
    ("mission_time_s", "mission time", "s"),
    ("waypoints_reached", "waypoints reached", ""),
    ("final_distance_m", "final distance", "m"),
    ("mean_power_w", "mean power", "W"),
    ("peak_power_w", "peak power", "W"),
    ("mean_swl_db", "mean source SWL", "dB"),
    ("peak_swl_db", "peak source SWL", "dB"),
    ("vinf_clamped_steps", "V_inf clamped steps", ""),
)


def register(subparsers: Any) -> None:
    """Add the ``evaluate`` sub-command."""
    p = subparsers.add_parser("evaluate", help="simulate a gain set on a mission and print its cost terms",
                              description="Simulate one PID gain set on a mission (paper Eq. 17 cost).")
    p.add_argument("--gains", default="manual",
                   help="manual | manual-damped | companion-gwo | path to a JSON file | '[15 numbers]'")
    p.add_argument("--mission", default="training_composite",
                   help="training_composite | unseen_test | path to a JSON mission file")
    p.add_argument("--turbulence", action="store_true", help="Dryden turbulence on")
    p.add_argument("--seed", type=int, default=0, help="turbulence seed (default 0)")
    p.add_argument("--rotor-model", default=None, help="rotor table kind (default: the scenario's)")
    p.add_argument("--json", action="store_true", help="print the Evaluation as JSON")
    p.set_defaults(func=handler)


def _parse_gains(text: str) -> np.ndarray:
    from sim.gains import GAIN_NAMES, GAIN_SET_NAMES, N_GAINS, named_gains

    if text in GAIN_SET_NAMES:
        return named_gains(text)
    stripped = text.strip()
    if stripped.startswith("["):
        try:
            data: Any = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise CliError(f"--gains: not a JSON list of {N_GAINS} numbers ({exc.msg})") from exc
    else:
        path = Path(text)
        if not path.is_file():
            raise CliError(f"--gains: {text!r} is neither a named set ({', '.join(GAIN_SET_NAMES)}), "
                           "a JSON list, nor a file")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CliError(f"--gains: cannot read {text}: {exc}") from exc
        if isinstance(data, dict) and "gains" in data:
            data = data["gains"]
        if isinstance(data, dict):
            missing = [n for n in GAIN_NAMES if n not in data]
            if missing:
                raise CliError(f"--gains: {text} lacks {', '.join(missing)}")
            data = [data[n] for n in GAIN_NAMES]
    if not isinstance(data, list) or len(data) != N_GAINS or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in data):
        raise CliError(f"--gains: need a list of {N_GAINS} numbers in the order {', '.join(GAIN_NAMES)}")
    return np.array(data, dtype=np.float64)


def _parse_mission(text: str) -> Any:
    from sim.missions import MISSION_NAMES, Mission, load_mission

    if text in MISSION_NAMES:
        return load_mission(text)
    path = Path(text)
    if not path.is_file():
        raise CliError(f"--mission: {text!r} is neither {' nor '.join(MISSION_NAMES)} nor a file")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CliError(f"--mission: cannot read {text}: {exc}") from exc
    try:
        if isinstance(data, list):
            return Mission.from_waypoints(data, name=path.stem)
        if isinstance(data, dict):
            data.setdefault("name", path.stem)
            return Mission.from_dict(data)
    except (ValueError, TypeError) as exc:
        raise CliError(f"--mission: {exc}") from exc
    raise CliError("--mission: the file must hold a waypoint list or {\"waypoints\": [...]}")


def handler(args: argparse.Namespace) -> int:
    """Run the evaluation and print it."""
    from sim.engine import evaluate
    from sim.params import Scenario

    gains = _parse_gains(args.gains)
    mission = _parse_mission(args.mission)
    if args.seed < 0:
        raise CliError("--seed must be >= 0")
    scenario = Scenario.default(mission, turbulence=args.turbulence)
    if args.rotor_model:
        scenario = scenario.replace(rotor_model=args.rotor_model)
    try:
        ev = evaluate(gains[None, :], scenario, np.array([args.seed]))[0]
    except (FileNotFoundError, ImportError) as exc:
        raise CliError(f"model data missing: {exc}") from exc
    if args.json:
        print(json.dumps({"mission": mission.name, "turbulence": bool(args.turbulence), **ev.to_dict()},
                         indent=1))
        return 0
    turb = f"on (seed {args.seed})" if args.turbulence else "off"
    print(f"mission {mission.name}, turbulence {turb}")
    print(f"{'term':22s} {'raw':>14s} {'weighted':>10s}")
    for name, value in ev.terms.items():
        print(f"{name:22s} {ev.raw[name]:14.6g} {value:10.2f}")
    print(f"{'total cost':22s} {'':14s} {ev.cost:10.2f}")
    for key, label, unit in _INDICATORS:
        v = ev.metrics[key]
        if key == "waypoints_reached":
            text = f"{int(v)} / {int(ev.metrics['n_waypoints'])}"
        else:
            text = f"{v:.2f} {unit}"
        print(f"{label:22s} {text}")
    print(f"{'abort reason':22s} {ev.abort_reason or '-'}")
    return 0
