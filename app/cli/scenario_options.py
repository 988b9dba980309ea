"""The scenario flags shared by `run` and `serve`, and the Scenario they describe."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from app.errors import MMLabError

SCENARIO_FLAGS: dict[str, str] = {
    "controller": "controller",
    "trajectory": "trajectory",
    "force": "force",
    "force_x": "force_x",
    "force_y": "force_y",
    "force_period": "force_period",
    "duration": "duration",
    "dt": "dt",
    "log_dt": "log_dt",
    "lam": "lam",
    "k": "K",
    "kf": "Kf",
    "ku": "Ku",
    "payload": "payload",
    "param_scale": "param_scale",
    "sensor_noise": "sensor_noise",
    "sensor_bias": "sensor_bias",
    "torque_limit": "torque_limit",
    "seed": "seed",
    "psi_hat0": "psi_hat0",
}
#: Option strings whose dest is not the flag's name with '-' for '_'.
_OPTION_OF_DEST: dict[str, str] = {"lam": "--lambda", "from_file": "--from"}


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    """The scenario flags shared by run and serve; None means 'scenario default'."""
    from app.control.controllers import CONTROLLERS
    from app.control.references import TRAJECTORIES
    from app.sim.forces import FORCE_TYPES

    g = p.add_argument_group("scenario (defaults: the paper's section 5)")
    g.add_argument(
        "--controller",
        type=_controller_choice,
        metavar="{" + ",".join(CONTROLLERS) + ",FILE.py}",
        help="default: adaptive (Theorem 3); FILE.py runs your own controller (README: Write your own controller)",
    )
    g.add_argument("--trajectory", choices=list(TRAJECTORIES), help="default: paper")
    g.add_argument("--force", choices=list(FORCE_TYPES), help="default: constant")
    g.add_argument("--force-x", type=float, metavar="N", help="F_0 x [N], default 50")
    g.add_argument("--force-y", type=float, metavar="N", help="F_0 y [N], default 20")
    g.add_argument("--force-period", type=float, metavar="S", help="sine/square period [s], default 10")
    g.add_argument("--duration", type=float, metavar="S", help="simulated time [s], default 30")
    g.add_argument("--dt", type=float, metavar="S", help="RK4 step [s], default 0.001")
    g.add_argument("--log-dt", type=float, metavar="S", help="CSV row period [s], default 0.01")
    g.add_argument("--lambda", dest="lam", type=float, nargs="+", metavar="L", help="Lambda: 1 or 4 values, default 2")
    g.add_argument("--k", type=float, nargs="+", metavar="K", help="K: 1 or 4 values, default 100")
    g.add_argument("--kf", type=float, nargs="+", metavar="KF", help="K_f: 1 or 2 values, default 5e-3")
    g.add_argument("--ku", type=float, nargs="+", metavar="KU", help="K_u: 1 or 8 values, default 2")
    g.add_argument("--payload", type=float, metavar="KG", help="unknown end-effector payload [kg], default 0")
    g.add_argument("--param-scale", type=float, metavar="X", help="plant masses/inertias x X, default 1")
    g.add_argument(
        "--sensor-noise",
        type=float,
        metavar="N",
        help="force sensor noise sigma per axis [N], default 0; only the measured controller reads the sensor",
    )
    g.add_argument(
        "--sensor-bias",
        type=float,
        nargs=2,
        metavar=("FX", "FY"),
        help="force sensor bias [N], default 0 0; only the measured controller reads the sensor",
    )
    g.add_argument("--torque-limit", type=float, metavar="NM", help="per-motor torque limit [N m], default none")
    g.add_argument("--seed", type=int, help="sensor-noise seed, default 0")
    g.add_argument(
        "--psi-hat0", type=float, nargs=8, metavar="P", help="initial Psi_hat (adaptive), Psi order; default zeros"
    )
    g.add_argument("--from", dest="from_file", metavar="FILE", help="start from the scenario of a CSV or JSON output")
    g.add_argument("--urdf", metavar="FILE", help="robot description (default: the paper's robot, shipped)")


def _controller_choice(value: str) -> str:
    """A built-in controller's name or a path ending in .py (argparse type)."""
    from app.control.controllers import CONTROLLERS, is_controller_file

    if value in CONTROLLERS or is_controller_file(value):
        return value
    raise argparse.ArgumentTypeError(f"invalid choice: {value!r} (choose from {', '.join(CONTROLLERS)} or a FILE.py)")


def scenario_from_args(args: argparse.Namespace) -> Any:
    """The Scenario the flags describe (a --from file first, explicit flags over it)."""
    from app.control.controllers import is_controller_file
    from app.sim.scenario import Scenario

    base: dict[str, Any] = {}
    if getattr(args, "from_file", None):
        base = load_scenario_dict(Path(args.from_file))
        named = base.get("controller")
        if isinstance(named, str) and is_controller_file(named) and getattr(args, "controller", None) is None:
            raise MMLabError(
                f"--from: {args.from_file} ran the controller file {named}; mm-lab runs a controller file only "
                f"when the command line names it: add --controller {named}"
            )
    for flag, field in SCENARIO_FLAGS.items():
        value = getattr(args, flag, None)
        if value is None:
            continue
        if field in ("lam", "K", "Kf", "Ku", "sensor_bias", "psi_hat0"):
            value = tuple(value)
        base[field] = value
    if base.get("force") in ("external", "callable") and getattr(args, "command", "") == "run":
        raise MMLabError(
            f"--from: that run was pushed by a {base['force']} force (the live drag or a script), which a "
            "headless run cannot replay; choose a force with --force"
        )
    if getattr(args, "dt", None) is not None and getattr(args, "log_dt", None) is None:
        dt = float(args.dt)  # keep rows ~10 ms apart, on a whole number of steps
        base["log_dt"] = dt * max(1, round(0.01 / dt)) if dt > 0 else 0.01
    return Scenario.from_dict(base)


def load_scenario_dict(path: Path) -> dict[str, Any]:
    """The scenario stored in an mm-lab CSV ('# scenario:' line) or summary JSON."""
    if not path.is_file():
        raise MMLabError(f"--from: no such file {path}")
    try:
        text = path.read_text()
        if path.suffix == ".json":
            data = json.loads(text)
            found = data.get("scenario", data) if isinstance(data, dict) else None
        else:
            line = next((ln for ln in text.splitlines()[:20] if ln.startswith("# scenario: ")), None)
            found = json.loads(line[len("# scenario: ") :]) if line else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MMLabError(f"--from: cannot read a scenario from {path}: {exc}") from None
    if not isinstance(found, dict):
        raise MMLabError(f"--from: {path} holds no scenario (an mm-lab CSV has a '# scenario:' line)")
    return dict(found)


def scenario_flags_given(args: argparse.Namespace) -> list[str]:
    """The scenario flags on the command line (their defaults are None), as typed; --urdf is not one."""
    dests = [*SCENARIO_FLAGS, "from_file"]
    return [_OPTION_OF_DEST.get(d, "--" + d.replace("_", "-")) for d in dests if getattr(args, d, None) is not None]
