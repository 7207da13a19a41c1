"""Robustness benchmark of the outer loops on the sweep engine (docs/robustness.md).

Six criteria after the robustness leaderboard of the double_pendulum project, each
the fraction of perturbed runs that still balance (metric ``success`` of
:mod:`pendubot.studies.sweep_metrics`), and the overall score, their mean:

``model``        one plant parameter (J1, J2, J, g1, g2, b, b1, c1) scaled by a factor in [0.5, 1.5];
                 the controllers keep the nominal values;
``vel_noise``    Gaussian noise on both velocity estimates the controllers receive;
``volt_noise``   Gaussian noise on the motor voltage;
``volt_response`` the voltage reaching the motor follows ``r = r_prev + k_resp (u - r_prev)``;
``delay``        transport delay of both measured angles (so of every estimate the controllers use);
``perturbation`` a torque pulse on the pendulum at a random time with a random amplitude.

The imperfections are :class:`pendubot_fmu.channel.Channel` nodes inserted into the
controller's scenario; the grids are :data:`GRIDS` (``QUICK_GRIDS`` for ``--quick``).
The controllers and their scenario at each h_sub come from ``controllers.toml``.
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.scenario import load_scenario
from pendubot_fmu.blocks import BASE_STEP, ParameterError, tick_time, ticks_of

from .sweep_metrics import Criteria
from .sweep import Job, Point, merge_overrides, resolve_scenario, seed_from


CONTROLLERS_FILE = Path(__file__).with_name("controllers.toml")
MODEL_PARAMETERS = ("J1", "J2", "J", "g1", "g2", "b", "b1", "c1")
CRITERIA = ("model", "vel_noise", "volt_noise", "volt_response", "delay", "perturbation")
LABELS = {"model": "Model parameters", "vel_noise": "Velocity noise", "volt_noise": "Voltage noise",
          "volt_response": "Voltage response", "delay": "Time delay", "perturbation": "Perturbations"}
#: Simulated time of every run (s), as the leaderboard's T = 10 s.
DURATION = 10.0
#: Width (s) of a perturbation pulse: the report's finger touch (0.1 N m for 0.1 s, nlc_5ms).
PULSE_WIDTH = 0.1


@dataclass(frozen=True)
class Grids:
    """The values each criterion is scored on.

    Parameters
    ----------
    model_factors : tuple of float
        Factors applied to each plant parameter in turn.
    vel_noise, volt_noise : tuple of float
        Noise standard deviations (rad/s on both velocities; V on the voltage).
    volt_response : tuple of float
        ``k_resp`` values.
    delay : tuple of float
        Transport delays (s) of the measured angles, whole 5 ms ticks.
    noise_repeats : int
        Runs per noise level (different seeds); a level passes when more than half of them succeed.
    perturbations : int
        Random perturbation runs.
    amplitude : tuple of float
        Range of the pulse amplitude (N m on the pendulum coordinate; sign random).
    window : tuple of float
        Range of the pulse start (s).
    """

    model_factors: tuple[float, ...]
    vel_noise: tuple[float, ...]
    volt_noise: tuple[float, ...]
    volt_response: tuple[float, ...]
    delay: tuple[float, ...]
    noise_repeats: int
    perturbations: int
    amplitude: tuple[float, float] = (0.05, 0.2)
    window: tuple[float, float] = (1.0, DURATION - 3.0)


def _lin(a: float, b: float, n: int) -> tuple[float, ...]:
    return tuple(round(float(x), 12) for x in np.linspace(a, b, n))


#: The full grids (21 values per criterion as the leaderboard; the delay in its 5 whole ticks up to 20 ms).
GRIDS = Grids(model_factors=_lin(0.5, 1.5, 21), vel_noise=_lin(0.0, 0.5, 21), volt_noise=_lin(0.0, 0.9, 21),
              volt_response=_lin(0.1, 1.9, 21), delay=(0.0, 0.005, 0.01, 0.015, 0.02), noise_repeats=3,
              perturbations=50)
#: The ``--quick`` grids: 5 values per criterion, one run per noise level, 5 perturbations.
QUICK_GRIDS = Grids(model_factors=_lin(0.5, 1.5, 5), vel_noise=_lin(0.0, 0.5, 5), volt_noise=_lin(0.0, 0.9, 5),
                    volt_response=_lin(0.1, 1.9, 5), delay=(0.0, 0.005, 0.01, 0.015, 0.02), noise_repeats=1,
                    perturbations=5)
QUICK_CONTROLLERS = ("nlc", "lqr", "mpc1", "mpc2")
QUICK_H_SUB = (0.005, 0.2)
H_SUB = (0.005, 0.2, 0.4, 0.6)

PARAM_TYPES = {"controller": "string", "h_sub": "float64", "criterion": "string", "parameter": "string",
               "value": "float64", "t_pert": "float64"}


class RobustnessError(ValueError):
    """A bad controller name, h_sub or controllers file; the message names it."""


@dataclass(frozen=True)
class Config:
    """One controller at one h_sub: its scenario and overrides."""

    controller: str
    label: str
    h_sub: float
    scenario: Path
    overrides: dict


def load_controllers(path: Path = CONTROLLERS_FILE) -> dict[str, dict]:
    """The controllers table: name -> ``{"label": str, "h_sub": {float: (Path, overrides)}}``.

    Raises
    ------
    RobustnessError
        On a malformed entry, naming the file and the entry.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise RobustnessError(f"{path}: {exc}") from None
    result = {}
    for name, entry in data.items():
        where = f"{path}: {name}"
        if not isinstance(entry, dict) or not isinstance(entry.get("h_sub"), dict):
            raise RobustnessError(f"{where}: expected a table with label and h_sub")
        configs = {}
        for key, value in entry["h_sub"].items():
            try:
                h = float(key)
            except ValueError:
                raise RobustnessError(f"{where}.h_sub.{key}: not a number of seconds") from None
            try:
                ticks_of(h, f"{where}.h_sub.{key}")
            except ParameterError as exc:
                raise RobustnessError(str(exc)) from None
            if isinstance(value, str):
                value = {"scenario": value}
            if not isinstance(value, dict) or not isinstance(value.get("scenario"), str):
                raise RobustnessError(f"{where}.h_sub.{key}: expected a scenario name or {{scenario, overrides}}")
            scenario = resolve_scenario(value["scenario"], Path(path).parent)
            if not scenario.exists():
                raise RobustnessError(f"{where}.h_sub.{key}: no such scenario {value['scenario']!r}")
            configs[h] = (scenario, value.get("overrides", {}))
        result[name] = {"label": entry.get("label", name), "h_sub": configs}
    return result


def select(controllers: dict, names: list[str] | None, h_subs: list[float] | None) -> list[Config]:
    """The configurations to score, in table order (a controller without an h_sub entry is left out there)."""
    names = names or list(controllers)
    unknown = [n for n in names if n not in controllers]
    if unknown:
        raise RobustnessError(f"unknown controller {unknown[0]!r} (known: {', '.join(controllers)})")
    try:
        wanted = [ticks_of(h, "--h-sub") for h in h_subs] if h_subs else None
    except ParameterError as exc:
        raise RobustnessError(str(exc)) from None
    configs = []
    for name in names:
        entry = controllers[name]
        by_ticks = {ticks_of(h, "h_sub"): h for h in entry["h_sub"]}
        for n in wanted or sorted(by_ticks):
            match = by_ticks.get(n)
            if match is not None:
                scenario, overrides = entry["h_sub"][match]
                configs.append(Config(name, entry["label"], match, scenario, overrides))
    if not configs:
        raise RobustnessError("--h-sub: no controller has a scenario at these sub-sampling periods")
    return configs


def _wiring(config: Config) -> tuple[dict[str, list], dict[str, float]]:
    """The connections of ``config``'s scenario rewired through the channels of each kind (``meas``,
    ``vel``, ``volt``), and the plant's nominal model parameters."""
    scenario = load_scenario(config.scenario, overrides=config.overrides)
    plant = next(n for n, node in scenario.nodes.items() if node.fmu == "plant")
    filt = next(n for n, node in scenario.nodes.items() if node.fmu == "filter")
    pairs = [(str(a), str(b)) for a, b in scenario.connections]
    taps = {
        "meas": {f"{plant}.phi_meas": "meas_phi", f"{plant}.psi_meas": "meas_psi"},
        "vel": {f"{filt}.phid": "vel_phi", f"{filt}.psid": "vel_psi"},
        "volt": {src: "volt" for src, dst in pairs if dst == f"{plant}.u"},
    }
    wirings = {}
    for kind, tap in taps.items():
        rewired = []
        for src, dst in pairs:
            if src in tap and not (kind == "volt" and dst != f"{plant}.u"):
                rewired.append([f"{tap[src]}.y", dst])
            else:
                rewired.append([src, dst])
        for src, channel in tap.items():
            rewired.append([src, f"{channel}.u"])
        wirings[kind] = rewired
    node = scenario.nodes[plant]
    values = node.block_class.resolve_parameters(node.all_parameters())
    return wirings, {name: values[name] for name in MODEL_PARAMETERS}


def _seed(*parts) -> int:
    """A 31-bit seed from the criterion's values (the same for every controller: common random numbers)."""
    return seed_from(json.dumps(parts))


def points(configs: list[Config], grids: Grids) -> list[Point]:
    """Every run of the benchmark: each configuration on each criterion's grid (the model factors
    scale the plant's nominal parameter values of the configuration's scenario)."""
    return [point for config in configs for point in _config_points(config, grids)]


def _config_points(config: Config, grids: Grids) -> list[Point]:
    """The runs of one configuration on every criterion's grid."""
    wiring, nominal = _wiring(config)
    key = f"{config.controller}@{config.h_sub:g}"
    base = merge_overrides(config.overrides, {"duration": DURATION, "disturbances": []})

    def point(criterion, value, extra, parameter="", replicate=0, t_pert=math.nan, seed=None):
        params = {"controller": config.controller, "h_sub": config.h_sub, "criterion": criterion,
                  "parameter": parameter, "value": float(value), "t_pert": t_pert}
        return Point(params, merge_overrides(base, extra), key, replicate, seed)

    def channels(kind, names, params):
        return {"connections": wiring[kind],
                "nodes": {n: {"fmu": "channel", "parameters": dict(p)} for n, p in zip(names, params)}}

    result = []
    for name in MODEL_PARAMETERS:
        for factor in grids.model_factors:
            value = nominal[name] * factor
            result.append(point("model", factor, {"nodes": {"plant": {"parameters": {name: value}}}}, name))
    for criterion, kind, names, field_name, values in (
            ("vel_noise", "vel", ("vel_phi", "vel_psi"), "noise_std", grids.vel_noise),
            ("volt_noise", "volt", ("volt",), "noise_std", grids.volt_noise)):
        for value in values:
            for rep in range(grids.noise_repeats):
                seed = _seed(criterion, value, rep)
                params = [{field_name: value, "seed": seed + i} for i in range(len(names))]
                result.append(point(criterion, value, channels(kind, names, params), replicate=rep, seed=seed))
    for value in grids.volt_response:
        result.append(point("volt_response", value, channels("volt", ("volt",), [{"k_resp": value}])))
    for value in grids.delay:
        delay = {"transport_delay": value}
        result.append(point("delay", value, channels("meas", ("meas_phi", "meas_psi"), [delay, delay])))
    rng = np.random.default_rng(_seed("perturbation", grids.perturbations))
    lo, hi = grids.amplitude
    for rep in range(grids.perturbations):
        start = tick_time(round(float(rng.uniform(*grids.window)) / BASE_STEP))
        amplitude = float(rng.uniform(lo, hi)) * (1.0 if rng.random() < 0.5 else -1.0)
        pulse = {"disturbances": [{"to": "plant.tau_d", "kind": "pulse", "start": start,
                                   "duration": PULSE_WIDTH, "value": amplitude}]}
        result.append(point("perturbation", amplitude, pulse, replicate=rep, t_pert=start))
    return result


def job(configs: list[Config], grids: Grids, mode: str, timeout: float) -> Job:
    """The sweep job of the benchmark (its hash covers the grids, the controllers and their scenarios)."""
    scenarios = {f"{c.controller}@{c.h_sub:g}": c.scenario for c in configs}
    digest = hashlib.sha256(json.dumps([grids.__dict__, [c.__dict__ for c in configs], mode, DURATION,
                                        Criteria().__dict__], sort_keys=True, default=str).encode())
    for path in sorted({c.scenario for c in configs}):
        digest.update(path.read_bytes())
    return Job(scenarios=scenarios, mode=mode, metrics=["success", "lost", "max_abs_phi", "max_abs_psi"],
               param_types=dict(PARAM_TYPES), spec_hash=digest.hexdigest()[:16], timeout=timeout,
               fmu_types={"channel"})


def scores(table, configs: list[Config], grids: Grids) -> list[dict]:
    """Score per configuration and criterion from the results table (errors and timeouts count as failures)."""
    rows = table.to_pylist()
    by_key: dict[tuple, list[dict]] = {}
    for row in rows:
        by_key.setdefault((row["controller"], row["h_sub"], row["criterion"]), []).append(row)
    result = []
    for config in configs:
        entry = {"controller": config.controller, "label": config.label, "h_sub": config.h_sub}
        problems = 0
        for criterion in CRITERIA:
            runs = [r for r in by_key.get((config.controller, config.h_sub, criterion), [])]
            problems += sum(r["status"] != "ok" for r in runs)
            ok = [bool(r["success"]) and r["status"] == "ok" for r in runs]
            if criterion in ("vel_noise", "volt_noise"):
                levels: dict[float, list[bool]] = {}
                for r, s in zip(runs, ok):
                    levels.setdefault(r["value"], []).append(s)
                ok = [float(np.mean(v)) > 0.5 for v in levels.values()]
            entry[criterion] = float(np.mean(ok)) if ok else math.nan
        entry["score"] = float(np.mean([entry[c] for c in CRITERIA]))
        entry["failed_runs"] = problems
        result.append(entry)
    return result


def write_tables(results: list[dict], out_dir: Path) -> tuple[Path, Path]:
    """``scores.csv`` and ``scores.md`` in ``out_dir``."""
    csv_path = out_dir / "scores.csv"
    md_path = out_dir / "scores.md"
    columns = ["controller", "h_sub", *CRITERIA, "score", "failed_runs"]
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for r in results:
            writer.writerow([r["label"], r["h_sub"], *[f"{r[c]:.3f}" for c in CRITERIA], f"{r['score']:.3f}",
                             r["failed_runs"]])
    md_path.write_text(markdown(results) + "\n", encoding="utf-8")
    return csv_path, md_path


def markdown(results: list[dict]) -> str:
    """The score table as Markdown (fractions in %, overall score 0-1)."""
    head = "| Controller | h_sub [s] | " + " | ".join(f"{LABELS[c]} [%]" for c in CRITERIA) + " | Score |"
    lines = [head, "|" + "---|" * (len(CRITERIA) + 3)]
    for r in results:
        cells = " | ".join("n/a" if math.isnan(r[c]) else f"{100 * r[c]:.1f}" for c in CRITERIA)
        lines.append(f"| {r['label']} | {r['h_sub']:g} | {cells} | {r['score']:.3f} |")
    return "\n".join(lines)


def plot(results: list[dict], out_dir: Path) -> list[Path]:
    """One bar chart per criterion (and one of the score): controllers on x, one bar per h_sub."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(r["label"] for r in results))
    h_subs = sorted({r["h_sub"] for r in results})
    width = 0.8 / len(h_subs)
    paths = []
    for criterion in (*CRITERIA, "score"):
        fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(labels) + 1.5), 3.5))
        for j, h in enumerate(h_subs):
            values = [next((r[criterion] for r in results if r["label"] == lab and r["h_sub"] == h), math.nan)
                      for lab in labels]
            ax.bar(np.arange(len(labels)) + (j - (len(h_subs) - 1) / 2) * width, values, width,
                   label=f"h_sub = {h:g} s")
        ax.set_xticks(np.arange(len(labels)), labels)
        ax.set_ylim(0.0, 1.05)
        ax.set_ylabel("success fraction" if criterion != "score" else "overall score")
        ax.set_title(LABELS.get(criterion, "Overall robustness score"))
        ax.grid(True, axis="y", alpha=0.4)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        fig.tight_layout()
        path = out_dir / f"{criterion}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
