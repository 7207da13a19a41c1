"""The FMUs: zero validation problems, complete model structure, self-contained, same results as in-process."""
import json
import subprocess
import sys
import textwrap
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from conftest import derived_scenario, read_columns
from cosim.master import Stop, run
from cosim.runtime import FMURuntime, InProcessRuntime, NodeError
from cosim.scenario import load_scenario
from pendubot_fmu.fmi.build import BUILD_INFO, build, fmu_path, is_current, source_hash
from pendubot_fmu.registry import BLOCKS


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_every_fmu_validates_with_zero_problems(fmu_dir, type_name):
    assert validate_fmu(str(fmu_path(fmu_dir, type_name))) == []


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_model_structure_and_bundle(fmu_dir, type_name):
    cls = BLOCKS[type_name]
    with zipfile.ZipFile(fmu_path(fmu_dir, type_name)) as z:
        names = z.namelist()
        root = ET.fromstring(z.read("modelDescription.xml"))
        info = json.loads(z.read(BUILD_INFO))
        requirements = z.read("resources/requirements.txt").decode().split()
    variables = root.find("ModelVariables").findall("ScalarVariable")
    inputs = {str(i + 1) for i, v in enumerate(variables) if v.get("causality") == "input"}
    outputs = root.find("ModelStructure/Outputs").findall("Unknown")
    initial = root.find("ModelStructure/InitialUnknowns").findall("Unknown")
    assert len(outputs) == len(initial) == len(cls.outputs)
    for unknown in outputs:
        deps = set(unknown.get("dependencies").split())
        assert deps == (inputs if cls.feedthrough else set())
    assert f"resources/pendubot_{type_name}_fmu.py" in names           # unique entry-script name
    bundled = {n for n in names if n.startswith("resources/pendubot_fmu/")}
    assert f"resources/{cls.__module__.replace('.', '/')}.py" in bundled      # the block's own module
    for tool in ("cli.py", "docs.py", "registry.py", "fmi/build.py", "fmi/host_shim.c"):
        assert f"resources/pendubot_fmu/{tool}" not in bundled               # lean: only what the block imports
    no_design = ("filter", "plant", "inner", "signal", "channel", "excitation")
    assert ("resources/pendubot_fmu/controllers/design.py" in bundled) == (type_name not in no_design)
    assert requirements == info["requirements"]
    assert requirements == {"filter": ["numpy", "scipy"], "plant": [], "inner": [], "signal": [], "channel": [],
                            "excitation": []}.get(
        type_name, ["control", "numpy", "osqp", "scipy"] if type_name == "cmpc" else ["control", "numpy", "scipy"])
    assert info["block"] == type_name and info["source_hash"] == source_hash()
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert {"rad", "rad/s"} <= units or type_name != "filter"


def test_build_skips_current_fmus_and_rebuilds_stale(tmp_path):
    paths = build(tmp_path, types=["filter"])
    mtime = paths[0].stat().st_mtime_ns
    assert build(tmp_path, types=["filter"])[0].stat().st_mtime_ns == mtime
    assert is_current(paths[0], source_hash()) and not is_current(paths[0], "0" * 64)
    paths[0].write_bytes(b"not a zip")
    assert not is_current(paths[0], source_hash())
    build(tmp_path, types=["filter"])
    assert is_current(paths[0], source_hash())


def test_fmu_mode_equals_inprocess_mode(tmp_path, fmu_dir):
    """Sub-sampled outer loop with delay, noise and a touch: every recorded value agrees to 1e-12."""
    extra = """
[nodes.plant.parameters]
noise_std = 0.0005
seed = 11
"""
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_25ms", "equality", extra))
    a = run(scenario, "fmu", tmp_path / "fmu", fmu_dir, plot=False, progress=False)
    b = run(scenario, "inprocess", tmp_path / "inproc", plot=False, progress=False)
    assert a.ok and b.ok
    da, db = read_columns(a.csv_path), read_columns(b.csv_path)
    assert list(da) == list(db) and len(da["time"]) == scenario.n_ticks + 1
    worst = max(np.max(np.abs(da[k] - db[k])) for k in da)
    assert worst <= 1e-12


def test_invalid_parameter_at_fmu_initialisation_is_a_clear_error(tmp_path, fmu_dir):
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "ok"))
    node = scenario.nodes["inner"]
    node.parameters["eps"] = -0.5          # bypass the scenario check: the FMU itself must refuse it
    with pytest.raises(NodeError) as err:
        FMURuntime(node, fmu_path(fmu_dir, "inner"), 1.0)
    assert "PendubotInnerLoop.fmu" in str(err.value) and "eps: must be > 0" in str(err.value)


def test_exception_in_do_step_stops_the_run_with_the_fmu_message(tmp_path, fmu_dir):
    """An absurd disturbance overflows the plant's encoder model: the exception in its doStep becomes an
    FMI error, the run stops at that tick with the FMU's message and keeps the rows before it."""
    extra = 'disturbances = [{ to = "plant.tau_d", kind = "step", start = 0.5, value = 1e308 }]\n'
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "blowup", extra))
    result = run(scenario, "fmu", tmp_path / "out", fmu_dir, plot=False, progress=False)
    assert not result.ok and result.reason is Stop.NODE_FAILED
    assert result.message.startswith("node 'plant' failed at t = 0.5")
    assert "PendubotPlant.fmu: fmi2DoStep returned status" in result.message
    assert "math domain error" in result.message
    data = read_columns(result.csv_path)
    assert data["time"][-1] == 0.5 and len(data["time"]) == 101


def test_repeated_failed_initialisations_leave_the_fmu_usable(tmp_path, fmu_dir):
    """pythonfmu releases the slave objects twice after an exception; the adapter compensates."""
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "again"))
    node = scenario.nodes["inner"]
    path = fmu_path(fmu_dir, "inner")
    for _ in range(6):
        node.parameters["eps"] = -0.5
        with pytest.raises(NodeError, match="eps: must be > 0"):
            FMURuntime(node, path, 1.0)
    node.parameters["eps"] = 0.05
    for _ in range(3):
        runtime = FMURuntime(node, path, 1.0)
        expected = InProcessRuntime(node).step(0, 1, [0.1, 0.0, 0.0, 0.0, 0.0])
        assert runtime.step(0, 1, [0.1, 0.0, 0.0, 0.0, 0.0]) == list(expected)
        runtime.close()


MANY_INSTANCES = textwrap.dedent("""
    import gc, json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(sys.argv[1])
    directory = extract(sys.argv[1])
    counts = []
    for k in range(20):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=directory, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"i{k}")
        fmu.instantiate()
        if k % 2:                                   # half of them fail: fmi2DoStep before initialisation
            try:
                fmu.doStep(0.0, 0.005)
            except FMICallException:
                pass
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.doStep(0.0, 0.005)
            fmu.terminate()
        fmu.freeInstance()
        counts.append(sys.getrefcount(sys.modules["pendubot_nlc_fmu"].__dict__))
        gc.collect()
    entry = sys.modules["pendubot_nlc_fmu"]
    for name in list(vars(entry)):                  # what the interpreter's teardown does to a module
        if name.startswith("_"):
            setattr(entry, name, None)
    gc.collect()
    print(json.dumps(counts))
""")


@pytest.mark.slow
def test_many_instances_keep_the_entry_module_alive_through_collection_and_teardown(fmu_dir):
    """pythonfmu 0.7 releases one reference to the entry script's globals that it never took, at every
    fmi2Instantiate: the script takes one per run, so the count stays constant over 20 instances
    (half of them failed), the cycle collector and a teardown of the module's names do not free the
    dict, and the process exits 0. With a releasable guard instead this aborted 8 of 20 runs with
    'free(): corrupted unsorted chunks' (docs/fmus.md)."""
    for _ in range(2):
        child = subprocess.run([sys.executable, "-c", MANY_INSTANCES, str(fmu_path(fmu_dir, "nlc"))],
                               capture_output=True, text=True, timeout=300)
        assert child.returncode == 0, child.stderr[-2000:]
        counts = json.loads(child.stdout.splitlines()[-1])
        assert len(set(counts)) == 1, counts


def test_each_instance_gets_its_own_messages_and_freed_ones_get_none(tmp_path, fmu_dir):
    """fmpy's logger proxy calls one Python logger per process: every FMI 2.0 instance routes through
    cosim.runtime's callback to its own sink, also after another instance was freed."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    from cosim.runtime import fmi2_callbacks, release_callbacks

    path = str(fmu_path(fmu_dir, "nlc"))
    md, directory = read_model_description(path), extract(path)
    hosts = []
    for name in ("first", "second", "third"):
        messages: list[str] = []
        callbacks = fmi2_callbacks(lambda status, text, messages=messages: messages.append(text))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=directory, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate(callbacks=callbacks, loggingOn=True)
        hosts.append((fmu, callbacks, messages))
    first, second, third = hosts
    third[0].freeInstance()
    release_callbacks(third[1])
    with pytest.raises(FMICallException):
        first[0].doStep(0.0, 0.005)                  # before initialisation: an error with a message
    assert any("fmi2DoStep before initialisation" in m for m in first[2])
    assert not second[2] and not third[2]
    for fmu, callbacks, _ in (first, second):
        fmu.freeInstance()
        release_callbacks(callbacks)


def test_fmus_bundle_the_block_core_only(fmu_dir):
    for path in sorted(fmu_dir.glob("*.fmu")):
        with zipfile.ZipFile(path) as z:
            bundled = {name.split("/")[1] for name in z.namelist() if name.startswith("resources/") and "/" in name[10:]}
            files = z.namelist()
        assert bundled == {"pendubot_fmu", "pythonfmu"}, path.name
        assert not [f for f in files if f.endswith(("/cli.py", "/docs.py"))], path.name
