"""Robustness benchmark of the outer loops on the sweep engine (docs/robustness.md).

Six criteria after the robustness leaderboard of the double_pendulum project, each
the fraction of perturbed runs that succeed, and the overall score, their mean:

``model``        one plant parameter changed at a time; the controllers keep the nominal values;
``vel_noise``    Gaussian noise on both velocity estimates the controllers receive;
``volt_noise``   Gaussian noise on the motor voltage;
``volt_response`` the voltage reaching the motor follows ``r = r_prev + k_resp (u - r_prev)``;
``delay``        transport delay of both measured angles (so of every estimate the controllers use);
``perturbation`` Gaussian torque pulses on both joints at random times with random amplitudes.

Two protocols (:data:`PROTOCOLS`): ``project`` balances this project's plant (eq. 2.1, Tables 2.1
and 5.1) from near upright; ``leaderboard`` swings up and balances the double_pendulum project's
pendubot (:mod:`pendubot_fmu.double_pendulum`) from hanging down on the leaderboard's own grids
and goal check. The imperfections are :class:`pendubot_fmu.channel.Channel` nodes and plant
parameters; the controllers and their scenario at each h_sub come from the protocol's controllers file.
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

from cosim.scenario import load_scenario, merge, plant_names
from pendubot_fmu.blocks import BASE_STEP, ParameterError, tick_time, ticks_of
from pendubot_fmu.channel import Channel
from pendubot_fmu.double_pendulum import LEADERBOARD_PENDUBOT, eq21_parameters, joint_torques_on_eq21
from pendubot_fmu.plant import Plant

from .sweep_metrics import Criteria
from .sweep_spec import Job, Point, c_twin_fault, effective_mode, resolve_scenario, seed_from

CONTROLLERS_FILE = Path(__file__).with_name("controllers.toml")
LEADERBOARD_CONTROLLERS_FILE = Path(__file__).with_name("leaderboard_controllers.toml")
MODEL_PARAMETERS = ("J1", "J2", "J", "g1", "g2", "b", "b1", "c1")
CRITERIA = ("model", "vel_noise", "volt_noise", "volt_response", "delay", "perturbation")
LABELS = {
    "model": "Model parameters",
    "vel_noise": "Velocity noise",
    "volt_noise": "Voltage noise",
    "volt_response": "Voltage response",
    "delay": "Time delay",
    "perturbation": "Perturbations",
}
#: Simulated time of every run (s), as the leaderboard's T = 10 s.
DURATION = 10.0
#: Eq. 2.1 parameters of the leaderboard's pendubot.
LEADERBOARD_EQ21 = eq21_parameters(LEADERBOARD_PENDUBOT)
#: A Gaussian pulse is sampled on the 5 ms ticks within this many standard deviations of its centre
#: (beyond, its value is below 4e-6 of its amplitude).
PULSE_SIGMAS = 5.0


@dataclass(frozen=True)
class Grids:
    """The values each criterion is scored on.

    Parameters
    ----------
    model : tuple of (str, tuple of float)
        Per varied parameter, its values. With ``factors``, multipliers of the plant's nominal eq. 2.1
        parameter; without, values of the double_pendulum parameter (:mod:`pendubot_fmu.double_pendulum`).
    factors : bool
        Whether ``model`` holds factors (``project``) or double_pendulum values (``leaderboard``).
    vel_noise, volt_noise : tuple of float
        Noise standard deviations (rad/s on both velocities; V on the voltage).
    volt_response : tuple of float
        ``k_resp`` values.
    delay : tuple of float
        Transport delays (s) of the measured angles.
    noise_repeats : int
        Runs per noise level (different seeds); a level passes when more than half of them succeed.
    perturbations : int
        Random perturbation runs.
    pulses_per_joint : int
        Gaussian torque pulses per joint and run.
    spacing : float
        Least time (s) between two pulse centres, and before the first.
    sigma : (float, float)
        Range of a pulse's standard deviation (s).
    amplitude : (float, float)
        Range of a pulse's amplitude magnitude (N m; sign random).
    """

    model: tuple[tuple[str, tuple[float, ...]], ...]
    vel_noise: tuple[float, ...]
    volt_noise: tuple[float, ...]
    volt_response: tuple[float, ...]
    delay: tuple[float, ...]
    noise_repeats: int
    perturbations: int
    factors: bool = True
    pulses_per_joint: int = 3
    spacing: float = 1.0
    sigma: tuple[float, float] = (0.05, 0.1)
    amplitude: tuple[float, float] = (0.5, 5.0)


#: Pulse amplitudes of the project protocol (N m): the same impulse as the report's finger touch
#: (0.1 N m for 0.1 s) is a Gaussian of 0.053 N m at sigma = 75 ms; the range spans the leaderboard's
#: factor 10, from a quarter to five times that impulse.
PROJECT_AMPLITUDE = (0.02, 0.2)


def _lin(a: float, b: float, n: int) -> tuple[float, ...]:
    return tuple(round(float(x), 12) for x in np.linspace(a, b, n))


def _par_list(nominal: float, low: float, high: float, n: int) -> tuple[float, ...]:
    """The leaderboard's ``get_par_list``: ``n`` (made odd, so that the nominal is one of them) values
    from ``low`` to ``high`` times ``nominal``."""
    return _lin(low * nominal, high * nominal, n + 1 - n % 2)


def _project_grids(n: int, noise_repeats: int, perturbations: int) -> Grids:
    return Grids(
        model=tuple((name, _lin(0.5, 1.5, n)) for name in MODEL_PARAMETERS),
        vel_noise=_lin(0.0, 0.5, n),
        volt_noise=_lin(0.0, 0.9, n),
        volt_response=_lin(0.1, 1.9, n),
        delay=(0.0, 0.005, 0.01, 0.015, 0.02),
        noise_repeats=noise_repeats,
        perturbations=perturbations,
        amplitude=PROJECT_AMPLITUDE,
    )


def _leaderboard_grids(n: int, noise_repeats: int, perturbations: int) -> Grids:
    """``leaderboard/pendubot/robustness_v2/benchmark_controller.py``'s grids (``n = 21`` there); the
    torque noise ``0-1.1 N m`` as voltage noise through ``b``."""
    dp = LEADERBOARD_PENDUBOT
    model = (
        ("Ir", _lin(0.0, 1e-4, n)),
        ("m1r1", _par_list(dp["m1"] * dp["r1"], 0.75, 1.25, n)),
        ("I1", _par_list(dp["I1"], 0.75, 1.25, n)),
        ("b1", _lin(-0.1, 0.1, n)),
        ("cf1", _lin(-0.2, 0.2, n)),
        ("m2r2", _par_list(dp["m2"] * dp["r2"], 0.75, 1.25, n)),
        ("m2", _par_list(dp["m2"], 0.75, 1.25, n)),
        ("I2", _par_list(dp["I2"], 0.75, 1.25, n)),
        ("b2", _lin(-0.1, 0.1, n)),
        ("cf2", _lin(-0.2, 0.2, n)),
    )
    return Grids(
        model=model,
        factors=False,
        vel_noise=_lin(0.0, 0.5, n),
        volt_noise=_lin(0.0, 1.1 / LEADERBOARD_EQ21["b"], n),
        volt_response=_lin(0.1, 2.0, n),
        delay=_lin(0.0, 0.04, n),
        noise_repeats=noise_repeats,
        perturbations=perturbations,
    )


@dataclass(frozen=True)
class Protocol:
    """A benchmark protocol: its grids, its controllers, its plant and its success metric.

    Parameters
    ----------
    name : str
        ``project`` or ``leaderboard``.
    grids, quick_grids : Grids
        The full grids and those of ``--quick``.
    controllers_file : Path
        Default controllers table.
    quick_controllers, h_sub, quick_h_sub : tuple
        Default controllers of ``--quick`` and default periods (s).
    plant_set : dict or None
        A double_pendulum parameter set applied (through :func:`eq21_parameters`) to every node
        that has the parameter (plant and controllers' models); None: the scenarios' own.
    success : str
        The metric a run succeeds by (:mod:`pendubot.studies.sweep_metrics`).
    """

    name: str
    grids: Grids
    quick_grids: Grids
    controllers_file: Path
    quick_controllers: tuple[str, ...]
    h_sub: tuple[float, ...]
    quick_h_sub: tuple[float, ...]
    plant_set: dict | None = None
    success: str = "success"

    @property
    def eq21(self) -> dict[str, float]:
        """The eq. 2.1 parameters of :attr:`plant_set` (empty without one)."""
        return eq21_parameters(self.plant_set) if self.plant_set else {}


PROTOCOLS = {
    "project": Protocol(
        "project",
        _project_grids(21, 3, 50),
        _project_grids(5, 1, 5),
        CONTROLLERS_FILE,
        ("nlc", "lqr", "mpc1", "mpc2"),
        (0.005, 0.2, 0.4, 0.6),
        (0.005, 0.2),
    ),
    "leaderboard": Protocol(
        "leaderboard",
        _leaderboard_grids(21, 10, 50),
        _leaderboard_grids(5, 1, 5),
        LEADERBOARD_CONTROLLERS_FILE,
        ("su_nlc",),
        (0.005,),
        (0.005,),
        plant_set=LEADERBOARD_PENDUBOT,
        success="goal_success",
    ),
}
#: The project protocol's grids (21 values per criterion as the leaderboard; the delay in its 5 whole ticks
#: up to 20 ms) and those of ``--quick`` (5 values per criterion, one run per noise level, 5 perturbations).
GRIDS = PROTOCOLS["project"].grids
QUICK_GRIDS = PROTOCOLS["project"].quick_grids
QUICK_CONTROLLERS = PROTOCOLS["project"].quick_controllers
QUICK_H_SUB = PROTOCOLS["project"].quick_h_sub
H_SUB = PROTOCOLS["project"].h_sub

PARAM_TYPES = {
    "controller": "string",
    "h_sub": "float64",
    "criterion": "string",
    "parameter": "string",
    "value": "float64",
    "t_pert": "float64",
    "pulses": "string",
}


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


def _wiring(config: Config, protocol: Protocol) -> tuple[dict[str, list], dict, dict[str, dict]]:
    """The connections of ``config``'s scenario rewired through the channels of each kind (``meas``,
    ``vel``, ``volt``), the plant's nominal parameters (all of them) and the protocol's parameter-set
    overrides (node -> the eq. 2.1 parameters it has)."""
    scenario = load_scenario(config.scenario, overrides=config.overrides)
    plant = plant_names(scenario.nodes)[0]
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
    parameter_set = {}
    for name, node in scenario.nodes.items():
        declared = {v.name for v in node.block_class.parameters}
        values = {k: v for k, v in protocol.eq21.items() if k in declared}
        if values:
            parameter_set[name] = values
    node = scenario.nodes[plant]
    nominal = node.block_class.resolve_parameters({**node.all_parameters(), **parameter_set.get(plant, {})})
    return wirings, nominal, parameter_set


def _seed(*parts) -> int:
    """A 31-bit seed from the criterion's values (the same for every controller: common random numbers)."""
    return seed_from(json.dumps(parts))


def _varied(name: str, value: float) -> dict:
    """The double_pendulum parameter set with ``name`` (a field, or the products ``m1r1``, ``m2r2``
    through the centre of mass, as the leaderboard varies them) set to ``value``."""
    dp = dict(LEADERBOARD_PENDUBOT)
    if name in ("m1r1", "m2r2"):
        dp[f"r{name[1]}"] = value / dp[f"m{name[1]}"]
    else:
        dp[name] = value
    return dp


def _accepted(block_class, params: dict) -> bool:
    """Whether ``block_class`` accepts ``params`` (a value it refuses is left out of the grid: n/a)."""
    try:
        block_class(**params)
    except ParameterError:
        return False
    return True


@dataclass(frozen=True)
class Pulse:
    """A Gaussian torque pulse ``amplitude exp(-(t - centre)^2 / (2 sigma^2))`` on ``joint`` (1: the
    shoulder, the arm coordinate; 2: the elbow, ``phi - psi``), as the leaderboard's perturbations."""

    joint: int
    centre: float
    sigma: float
    amplitude: float

    def __str__(self) -> str:
        return f"{self.joint}@{self.centre:.4f}/{self.sigma:.4f}:{self.amplitude:+.4f}"


def pulse_train(rng: np.random.Generator, grids: Grids, duration: float) -> list[Pulse]:
    """The leaderboard's random perturbation (``get_random_gauss_perturbation_array``): ``2 k`` centres,
    each ``spacing`` plus a uniform share of the slack after the one before (the first after ``spacing``),
    shuffled between the joints; sigma uniform in ``grids.sigma``; amplitude magnitude uniform in
    ``grids.amplitude``, sign random."""
    n = 2 * grids.pulses_per_joint
    slack = (duration - (n + 1) * grids.spacing) / n
    centres, t = [], 0.0
    for _ in range(n):
        t += grids.spacing + float(rng.random()) * slack
        centres.append(t)
    rng.shuffle(centres)
    pulses = []
    for i, centre in enumerate(centres):
        sigma = float(rng.uniform(*grids.sigma))
        magnitude = float(rng.uniform(*grids.amplitude))
        pulses.append(Pulse(1 + i // grids.pulses_per_joint, centre, sigma, magnitude if rng.random() < 0.5 else -magnitude))
    return pulses


def pulse_tables(pulses: list[Pulse], duration: float) -> dict[str, list[list[float]]]:
    """The plant's disturbance inputs (``tau_arm``, ``tau_d``) as ``table`` signals: the pulses
    sampled at the start of each 5 ms tick within :data:`PULSE_SIGMAS` of a centre, mapped onto
    eq. 2.1's coordinates (:func:`joint_torques_on_eq21`), 0 elsewhere."""
    n_ticks = ticks_of(duration, "duration")
    ticks = sorted(
        {
            k
            for p in pulses
            for k in range(
                max(0, math.ceil((p.centre - PULSE_SIGMAS * p.sigma) / BASE_STEP)),
                min(n_ticks, math.floor((p.centre + PULSE_SIGMAS * p.sigma) / BASE_STEP) + 1),
            )
        }
    )
    tables: dict[str, list[list[float]]] = {"tau_arm": [], "tau_d": []}
    for i, k in enumerate(ticks):
        t = tick_time(k)
        joint = [0.0, 0.0]
        for p in pulses:
            joint[p.joint - 1] += p.amplitude * math.exp(-((t - p.centre) ** 2) / (2.0 * p.sigma**2))
        arm, pend = joint_torques_on_eq21(*joint)
        for name, value in (("tau_arm", arm), ("tau_d", pend)):
            tables[name].append([t, value])
        if i + 1 == len(ticks) or ticks[i + 1] != k + 1:
            for name in tables:
                tables[name].append([tick_time(k + 1), 0.0])
    return tables


def points(configs: list[Config], grids: Grids, protocol: Protocol | None = None) -> list[Point]:
    """Every run of the benchmark: each configuration on each criterion's grid (default protocol:
    ``project``). Values a block refuses (a motor inertia eq. 2.1 cannot hold, negative friction,
    ``k_resp = 2``, a delay that is not whole 5 ms ticks) are left out."""
    protocol = protocol or PROTOCOLS["project"]
    return [point for config in configs for point in _config_points(config, grids, protocol)]


def _config_points(config: Config, grids: Grids, protocol: Protocol) -> list[Point]:
    """The runs of one configuration on every criterion's grid."""
    wiring, nominal, parameter_set = _wiring(config, protocol)
    key = f"{config.controller}@{config.h_sub:g}"
    base = merge(
        config.overrides, {"duration": DURATION, "disturbances": [], "nodes": {n: {"parameters": v} for n, v in parameter_set.items()}}
    )

    def point(criterion, value, extra, parameter="", replicate=0, t_pert=math.nan, seed=None, pulses=""):
        params = {
            "controller": config.controller,
            "h_sub": config.h_sub,
            "criterion": criterion,
            "parameter": parameter,
            "value": float(value),
            "t_pert": t_pert,
            "pulses": pulses,
        }
        return Point(params, merge(base, extra), key, replicate, seed)

    def channels(kind, names, params):
        return {"connections": wiring[kind], "nodes": {n: {"fmu": "channel", "parameters": dict(p)} for n, p in zip(names, params)}}

    result = []
    for name, values in grids.model:
        for value in values:
            if grids.factors:
                changed = {name: nominal[name] * value}
            else:
                try:
                    changed = {k: v for k, v in eq21_parameters(_varied(name, value)).items() if v != nominal[k]}
                except ParameterError:
                    continue
            if _accepted(Plant, {**nominal, **changed}):
                result.append(point("model", value, {"nodes": {"plant": {"parameters": changed}}}, name))
    for criterion, kind, names, field_name, values in (
        ("vel_noise", "vel", ("vel_phi", "vel_psi"), "noise_std", grids.vel_noise),
        ("volt_noise", "volt", ("volt",), "noise_std", grids.volt_noise),
    ):
        for value in values:
            for rep in range(grids.noise_repeats):
                seed = _seed(criterion, value, rep)
                params = [{field_name: value, "seed": seed + i} for i in range(len(names))]
                result.append(point(criterion, value, channels(kind, names, params), replicate=rep, seed=seed))
    for value in grids.volt_response:
        if _accepted(Channel, {"k_resp": value}):
            result.append(point("volt_response", value, channels("volt", ("volt",), [{"k_resp": value}])))
    for value in grids.delay:
        delay = {"transport_delay": value}
        if _accepted(Channel, delay):
            result.append(point("delay", value, channels("meas", ("meas_phi", "meas_psi"), [delay, delay])))
    rng = np.random.default_rng(_seed("perturbation", grids.perturbations))
    for rep in range(grids.perturbations):
        pulses = pulse_train(rng, grids, DURATION)
        tables = pulse_tables(pulses, DURATION)
        extra = {"disturbances": [{"to": f"plant.{name}", "kind": "table", "table": table} for name, table in tables.items()]}
        result.append(
            point(
                "perturbation",
                max(abs(p.amplitude) for p in pulses),
                extra,
                replicate=rep,
                t_pert=min(p.centre for p in pulses),
                pulses="; ".join(map(str, pulses)),
            )
        )
    return result


def check_c_twins(configs: list[Config], extra_types: tuple[str, ...] = ()) -> None:
    """Refuse the first configuration with a block that has no C twin (nor one of ``extra_types``).

    Raises
    ------
    RobustnessError
        ``--fmu-kind c: <controller> at h_sub = <s> s (<scenario file>): node '<node>': block '<type>' has no C twin (...)``.
    """
    for config in configs:
        fault = c_twin_fault(load_scenario(config.scenario, overrides=config.overrides), extra_types)
        if fault:
            raise RobustnessError(f"--fmu-kind c: {config.controller} at h_sub = {config.h_sub:g} s ({config.scenario.name}): {fault}")


def study_job(
    configs: list[Config],
    study: list,
    mode: str,
    fmu_kind: str,
    timeout: float,
    metrics: list[str],
    param_types: dict[str, str],
    duration: float = DURATION,
    fmu_types: tuple[str, ...] = (),
) -> Job:
    """The sweep job of a study of ``configs`` (robustness, region of attraction) on the sweep engine.

    Parameters
    ----------
    configs : list of Config
        The configurations; with ``mode = "fmu"`` and ``fmu_kind = "c"`` each must have a C twin of every
        block (:func:`check_c_twins`, before anything runs).
    study : list
        What else determines the study's results (JSON-serialisable), hashed before the configurations.
    mode, fmu_kind : str
        How the blocks run (:func:`pendubot.studies.sweep_spec.effective_mode`).
    timeout : float
        Per-run timeout (s).
    metrics : list of str
        The metrics of each run.
    param_types : dict of str to str
        The parameter columns.
    duration : float
        Simulated time of each run (s).
    fmu_types : tuple of str
        Block types the points add to the configurations' scenarios.

    Returns
    -------
    Job
        Its hash covers ``study``, the configurations, the effective mode, ``duration``, the default
        success bands and the text of the configurations' scenarios.
    """
    if mode == "fmu" and fmu_kind == "c":
        check_c_twins(configs, fmu_types)
    digest = hashlib.sha256(
        json.dumps(
            [*study, [c.__dict__ for c in configs], effective_mode(mode, fmu_kind), duration, Criteria().__dict__],
            sort_keys=True,
            default=str,
        ).encode()
    )
    for path in sorted({c.scenario for c in configs}):
        digest.update(path.read_bytes())
    return Job(
        scenarios={f"{c.controller}@{c.h_sub:g}": c.scenario for c in configs},
        mode=mode,
        metrics=metrics,
        param_types=dict(param_types),
        spec_hash=digest.hexdigest()[:16],
        timeout=timeout,
        fmu_types=set(fmu_types),
        fmu_kind=fmu_kind,
    )


def job(configs: list[Config], grids: Grids, mode: str, timeout: float, protocol: Protocol | None = None, fmu_kind: str = "python") -> Job:
    """The sweep job of the benchmark (its hash covers the protocol, the grids, the controllers and their scenarios).

    Raises
    ------
    RobustnessError
        With ``fmu_kind = "c"`` in ``fmu`` mode, for a configuration with a block that has no C twin.
    """
    protocol = protocol or PROTOCOLS["project"]
    metrics = ["success", "goal_success", "lost", "max_abs_phi", "max_abs_psi"]
    study = [protocol.name, protocol.eq21, grids.__dict__]
    return study_job(configs, study, mode, fmu_kind, timeout, metrics, PARAM_TYPES, fmu_types=("channel",))


def scores(table, configs: list[Config], grids: Grids, success: str = "success") -> list[dict]:
    """Score per configuration and criterion from the results table, a run succeeding by the metric
    ``success`` (errors and timeouts count as failures)."""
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
            ok = [bool(r[success]) and r["status"] == "ok" for r in runs]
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
            writer.writerow([r["label"], r["h_sub"], *[f"{r[c]:.3f}" for c in CRITERIA], f"{r['score']:.3f}", r["failed_runs"]])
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
            values = [next((r[criterion] for r in results if r["label"] == lab and r["h_sub"] == h), math.nan) for lab in labels]
            ax.bar(np.arange(len(labels)) + (j - (len(h_subs) - 1) / 2) * width, values, width, label=f"h_sub = {h:g} s")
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
