"""Fuzz tests (Hypothesis): hostile scenario files through ``pendubot simulate`` and hostile FMI call sequences.

* 300 generated scenario files, most of them derived from a shipped scenario with a few fields
  replaced by hostile values (names, paths, types, NaN/inf, huge numbers, unknown keys, graphs):
  exit 0, 1 or 2, no traceback, one stderr line on 1 and 2, nothing written outside ``--out``
  (and nothing at all on 2);
* 100 generated FMI call sequences against the built FMUs through fmpy: every failure is an FMI
  status (never a Python exception in the host, a crash or a hang), a failure latches (every later
  call fails until fmi2Reset), and the voltage outputs are always finite.

Both are derandomised (a fixed seed) and keep no example database, so a run is reproducible.
"""

import contextlib
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from conftest import SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pendubot.cli import main
from pendubot_fmu.registry import BLOCKS

FUZZ = settings(
    database=None,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)

# ---------------------------------------------------------------- scenario files


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: JSON's escapes, which TOML shares, and DEL escaped (JSON leaves it)."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def toml_value(value) -> str:
    """``value`` as a TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{toml_string(k)} = {toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(value)


def toml_document(data: dict) -> str:
    return "".join(f"{toml_string(key)} = {toml_value(value)}\n" for key, value in data.items())


numbers = st.one_of(
    st.sampled_from(
        [
            0,
            1,
            -1,
            0.0,
            0.005,
            0.01,
            0.025,
            0.1,
            0.2,
            1e-9,
            1e9,
            1e300,
            -1e300,
            math.nan,
            math.inf,
            -math.inf,
            0.007,
            2**63,
            -(2**63),
            1000000000,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**64), max_value=2**64),
)
hostile_strings = st.sampled_from(
    [
        "",
        "../escape_name",
        "/abs/path",
        "a/b",
        "nul\x00byte",
        "x" * 300,
        "..",
        ".",
        "nlc",
        "plant",
        "plant.u",
        "inner.u",
        "outer.yref",
        "fast",
        "é",
        "a,b",
        "\n",
        "nlc_5ms.toml",
        "/dev/zero",
        "/etc/passwd",
    ]
)
leaf = st.one_of(numbers, st.booleans(), hostile_strings, st.text(max_size=12))
values = st.recursive(
    leaf, lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)), max_leaves=6
)
PORTS = sorted(
    {
        f"{n}.{v}"
        for n, fmu in (("plant", "plant"), ("filter", "filter"), ("outer", "nlc"), ("inner", "inner"))
        for v in [x.name for x in BLOCKS[fmu].inputs + BLOCKS[fmu].outputs]
    }
)
ports = st.one_of(st.sampled_from(PORTS), hostile_strings)


@st.composite
def node_specs(draw):
    fmu = draw(st.one_of(st.sampled_from(sorted(BLOCKS)), values))
    spec = {"fmu": fmu}
    if draw(st.booleans()):
        spec["period"] = draw(st.one_of(st.sampled_from([0.005, 0.01, 0.025, 0.05]), numbers, values))
    if draw(st.integers(0, 4)) == 0:
        spec["delay"] = draw(st.one_of(st.sampled_from([0, 1, 2, True]), values))
    if isinstance(fmu, str) and fmu in BLOCKS and draw(st.booleans()):
        declared = [v for v in BLOCKS[fmu].parameters]
        chosen = draw(st.lists(st.sampled_from(declared), max_size=3, unique_by=lambda v: v.name))
        spec["parameters"] = {v.name: draw(st.one_of(st.just(v.default), numbers, values)) for v in chosen}
    if draw(st.integers(0, 9)) == 0:
        spec[draw(st.text(max_size=5))] = draw(values)
    return spec


@st.composite
def scenarios(draw, workdir: Path):
    """A shipped scenario (extended) with 0 to 3 of its fields replaced by hostile values."""
    base = draw(st.sampled_from(["nlc_5ms", "mpc1_5ms", "lqr_200ms", "arm_bound_cmpc", "swingup_nlc", "pd_25ms"]))
    data: dict = {"extends": (SCENARIOS / f"{base}.toml").as_posix(), "name": "fuzz", "duration": 0.05}
    for field in draw(st.lists(st.sampled_from(MUTATIONS), max_size=3)):
        if field == "extends":
            data["extends"] = draw(
                st.one_of(
                    st.sampled_from(
                        [
                            "",
                            "/dev/zero",
                            "../fifo.toml",
                            "missing.toml",
                            "../self.toml",
                            "a\x00b.toml",
                            "../../etc/passwd",
                            "../big.toml",
                            "../zero.toml",
                        ]
                    ),
                    values,
                )
            )
        elif field == "no extends":
            data.pop("extends", None)
        elif field == "name":
            data["name"] = draw(
                st.one_of(
                    hostile_strings, st.just(str(workdir / "abs_escape")), values, st.text(alphabet="abcXYZ019_.-", min_size=1, max_size=8)
                )
            )
        elif field == "duration":
            data["duration"] = draw(st.one_of(numbers, values))
        elif field == "description":
            data["description"] = draw(st.one_of(st.text(max_size=20), values))
        elif field == "nodes":
            data["nodes"] = draw(
                st.one_of(
                    st.dictionaries(st.sampled_from(["plant", "filter", "outer", "inner", "x.y", "a,b", ""]), node_specs(), max_size=4),
                    values,
                )
            )
        elif field == "node":
            if not isinstance(data.get("nodes"), dict):  # an earlier mutation set a hostile value
                data["nodes"] = {}
            data["nodes"][draw(st.sampled_from(["plant", "filter", "outer", "inner"]))] = draw(node_specs())
        elif field == "connections":
            data["connections"] = draw(st.one_of(st.lists(st.lists(ports, max_size=3), max_size=4), values))
        elif field == "record":
            data["record"] = draw(st.one_of(st.lists(ports, max_size=4), values))
        elif field == "disturbances":
            data["disturbances"] = draw(
                st.one_of(
                    st.lists(
                        st.fixed_dictionaries(
                            {"to": ports},
                            optional={
                                "kind": st.sampled_from(["pulse", "step", "x"]),
                                "start": numbers,
                                "duration": numbers,
                                "value": numbers,
                            },
                        ),
                        max_size=2,
                    ),
                    values,
                )
            )
        elif field == "limits":
            data["limits"] = draw(st.one_of(st.dictionaries(ports, numbers, max_size=2), values))
        else:
            data[draw(st.text(max_size=8))] = draw(values)
    return data


MUTATIONS = [
    "extends",
    "no extends",
    "name",
    "duration",
    "description",
    "nodes",
    "node",
    "node",
    "node",
    "connections",
    "record",
    "disturbances",
    "limits",
    "unknown key",
]


def tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_fuzz_scenario_files():
    work = Path(tempfile.mkdtemp(prefix="pendubot_fuzz_"))
    try:
        os.mkfifo(work / "fifo.toml")
        (work / "big.toml").write_text("#" * (2 << 20))
        (work / "zero.toml").symlink_to("/dev/zero")
        (work / "self.toml").write_text('extends = "self.toml"\nduration = 1.0\n')
        counter = iter(range(10**6))
        outcomes = {0: 0, 1: 0, 2: 0}

        @settings(FUZZ, max_examples=int(os.environ.get("PENDUBOT_FUZZ_SCENARIOS", 300)))
        @given(data=st.data())
        def one(data):
            case = work / f"case{next(counter)}"
            case.mkdir()
            scenario = data.draw(scenarios(case))
            path = case / "scenario.toml"
            path.write_text(toml_document(scenario), encoding="utf-8")
            out = case / "out"
            before = tree(work)
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(["simulate", str(path), "--mode", "inprocess", "--out", str(out), "-q", "--no-plot"])
            text = err.getvalue()
            assert code in (0, 1, 2), (code, text)
            assert "Traceback" not in text
            lines = text.splitlines()
            assert len(lines) == (0 if code == 0 else 1), text
            new = {p for p in tree(work) - before if p != f"{case.name}/out" and not p.startswith(f"{case.name}/out/")}
            assert not new, (new, text)
            if code == 2:
                assert not out.exists(), text
            outcomes[code] += 1
            shutil.rmtree(case)

        one()
        # the generator reaches every outcome (a fuzz run that refuses everything would test little)
        assert outcomes[0] > 0 and outcomes[2] > 0, outcomes
    finally:
        shutil.rmtree(work, ignore_errors=True)


# ---------------------------------------------------------------- FMI call sequences

VOLTAGE_BLOCKS = {"inner", "supervisor", "iofl_swingup", "simple_swingup"}
STEPS = [0.005, 0.01, 0.025, 0.0, -0.005, math.nan, math.inf, 0.0075, 1e300]


def calls(n_vars: int):
    """A call sequence: often initialised first, then random calls with valid steps weighted up."""
    vr = st.one_of(st.integers(0, n_vars - 1), st.sampled_from([n_vars, 10_000]))
    real = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 0.1, 0.005, 1e308]))
    good_step = st.tuples(st.just("doStep"), st.just("next"), st.just(0.005))
    prefix = st.sampled_from([[], [("init",)], [("init",)], [("init",), ("doStep", "next", 0.005)]])
    body = st.lists(
        st.one_of(
            good_step,
            good_step,
            good_step,
            st.tuples(st.just("setupExperiment")),
            st.tuples(st.just("enterInitializationMode")),
            st.tuples(st.just("exitInitializationMode")),
            st.tuples(st.just("init")),
            st.tuples(st.just("terminate")),
            st.tuples(st.just("reset")),
            st.tuples(st.just("getFMUstate")),
            st.tuples(st.just("setReal"), st.lists(vr, min_size=1, max_size=3), real),
            st.tuples(st.just("setInteger"), st.lists(vr, min_size=1, max_size=2), st.integers(-(2**31), 2**31 - 1)),
            st.tuples(st.just("setBoolean"), st.lists(vr, min_size=1, max_size=2), st.booleans()),
            st.tuples(
                st.just("setString"),
                st.lists(vr, min_size=1, max_size=2),
                st.text(alphabet=st.characters(blacklist_characters="\x00"), max_size=10),
            ),
            st.tuples(
                st.just("doStep"), st.one_of(st.just("next"), st.floats(allow_nan=True, allow_infinity=True)), st.sampled_from(STEPS)
            ),
            st.tuples(st.just("doStep"), st.just("next"), st.just(0.005)),
            st.tuples(st.just("getReal"), st.lists(vr, max_size=3)),
            st.tuples(st.just("getInteger"), st.lists(vr, max_size=3)),
            st.tuples(st.just("getBoolean"), st.lists(vr, max_size=2)),
            st.tuples(st.just("getString"), st.lists(vr, max_size=2)),
        ),
        min_size=1,
        max_size=15,
    )
    return st.builds(lambda a, b: a + b, prefix, body)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_fuzz_fmi_call_sequences(unpacked_fmus):
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    statistics = {"ok": 0, "failed": 0, "steps": 0}

    @settings(FUZZ, max_examples=int(os.environ.get("PENDUBOT_FUZZ_SEQUENCES", 100)))
    @given(data=st.data())
    def one(data):
        type_name = data.draw(st.sampled_from(sorted(BLOCKS)))
        md, directory = unpacked_fmus[type_name]
        variables = md.modelVariables
        sequence = data.draw(calls(len(variables)))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=directory, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fuzz")
        fmu.instantiate(loggingOn=False)
        voltages = [v.valueReference for v in variables if v.name == "u" and v.causality == "output"] if type_name in VOLTAGE_BLOCKS else []
        failed = False
        next_time = 0.0
        try:
            for call, *args in sequence:
                try:
                    if call == "init":
                        fmu.setupExperiment(startTime=0.0)
                        fmu.enterInitializationMode()
                        fmu.exitInitializationMode()
                    elif call == "setupExperiment":
                        fmu.setupExperiment(startTime=0.0)
                    elif call == "reset":
                        fmu.reset()
                        failed, next_time = False, 0.0
                        continue
                    elif call == "doStep":
                        t = next_time if args[0] == "next" else args[0]
                        fmu.doStep(t, args[1])
                        next_time = t + args[1]
                        statistics["steps"] += 1
                        if voltages:
                            assert all(math.isfinite(v) for v in fmu.getReal(voltages))
                    elif call in ("setReal", "setInteger", "setBoolean", "setString"):
                        vrs, value = args
                        getattr(fmu, call)(vrs, [value] * len(vrs))
                    elif call in ("getReal", "getInteger", "getBoolean", "getString"):
                        got = getattr(fmu, call)(args[0])
                        if call == "getReal" and not failed:
                            for vr, value in zip(args[0], got):
                                assert vr not in voltages or math.isfinite(value)
                    else:
                        getattr(fmu, call)()
                    assert not failed, f"{call} returned OK after an earlier failure (fatal must latch)"
                    statistics["ok"] += 1
                except FMICallException:
                    failed = True
                    statistics["failed"] += 1
        finally:
            fmu.freeInstance()

    one()
    assert statistics["ok"] > 0 and statistics["failed"] > 0 and statistics["steps"] > 0, statistics
