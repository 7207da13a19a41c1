"""The kernel (cosim.graph): execution order, algorithms, observers, manipulators, errors."""
from __future__ import annotations

import time

import pytest

from cosim.graph import GaussSeidel, Jacobi, LimitCheck, Node, RealTime, Recorder, execute, execution_order, wire
from cosim.runtime import open_runtime
from cosim.scenario import load_scenario

from conftest import derived_scenario


class Rows:
    """A sink that keeps the rows."""

    def __init__(self):
        self.rows = []

    def write(self, row):
        self.rows.append(row)


def nodes_of(scenario):
    nodes = {}
    for name in execution_order(scenario.nodes, scenario.connections):
        spec = scenario.nodes[name]
        nodes[name] = Node(name, open_runtime(spec, "inprocess", None, scenario.duration), spec)
    return nodes


def run_rows(scenario, algorithm):
    nodes = nodes_of(scenario)
    wiring = wire(scenario, nodes)
    sink = Rows()
    recorder = Recorder(sink, wiring.record)
    outcome = execute(list(nodes.values()), algorithm, [recorder, LimitCheck(wiring.limits, recorder)],
                      scenario.n_ticks)
    return outcome, sink.rows


def test_execution_order_is_topological_with_the_plant_last(tmp_path):
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "order"))
    assert execution_order(scenario.nodes, scenario.connections) == ["filter", "outer", "inner", "plant"]


@pytest.mark.realtime
def test_real_time_gives_the_same_rows_as_gauss_seidel_paced_on_the_base_step(tmp_path):
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "rt", "duration = 0.2\n"))
    _, expected = run_rows(scenario, GaussSeidel())
    algorithm = RealTime(GaussSeidel())
    start = time.monotonic()
    outcome, rows = run_rows(scenario, algorithm)
    assert outcome.ok and rows == expected
    assert time.monotonic() - start >= 0.2        # 41 ticks, the first one deadline period after the start
    assert len(algorithm.lateness) == 41 and min(algorithm.lateness) >= 0


class SampledPlant:
    """A plant runtime that is also a Sampler: it logs when it is sampled and when it steps."""

    def __init__(self, runtime, events):
        self.runtime, self.events = runtime, events
        self.outputs, self.pub = runtime.outputs, runtime.pub

    def sample(self, tick):
        self.events.append(("sample", tick))
        return self.pub

    def step(self, tick, n_ticks, u):
        self.events.append(("step", tick))
        self.pub = self.runtime.step(tick, n_ticks, u)
        return self.pub

    def close(self):
        self.runtime.close()


def test_gauss_seidel_samples_a_sampler_first_and_steps_it_last(tmp_path):
    """The HIL master's rig: sampled before the controllers, actuated after the observers; the same rows."""
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "sampled", "duration = 0.05\n"))
    _, expected = run_rows(scenario, GaussSeidel())
    nodes = nodes_of(scenario)
    events = []
    nodes["plant"].runtime = SampledPlant(nodes["plant"].runtime, events)
    wiring = wire(scenario, nodes)

    class Seen:
        def observe(self, tick):
            events.append(("observe", tick))

    sink = Rows()
    outcome = execute(list(nodes.values()), RealTime(GaussSeidel(), keep=False),
                      [Recorder(sink, wiring.record), Seen()], scenario.n_ticks)
    assert outcome.ok and sink.rows == expected
    assert events[:6] == [("sample", 0), ("observe", 0), ("step", 0), ("sample", 1), ("observe", 1), ("step", 1)]
    assert events[-2:] == [("sample", 10), ("observe", 10)]          # the final tick steps nothing


def test_jacobi_publishes_a_step_at_its_end_so_delay_changes_nothing(tmp_path):
    delayed = load_scenario(derived_scenario(tmp_path, "nlc_25ms", "delayed", "duration = 0.5\n"))
    prompt = load_scenario(derived_scenario(tmp_path, "nlc_25ms", "prompt", "duration = 0.5\n[nodes.outer]\ndelay = 0\n"))
    (ok_delayed, rows_delayed), (ok_prompt, rows_prompt) = run_rows(delayed, Jacobi()), run_rows(prompt, Jacobi())
    assert ok_delayed.ok and ok_prompt.ok and rows_delayed == rows_prompt


def test_a_node_error_ends_the_run_and_names_the_node(tmp_path):
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "fails", "duration = 0.1\n"))
    nodes = nodes_of(scenario)
    wiring = wire(scenario, nodes)

    def broken(tick, n_ticks, u):
        raise ArithmeticError("boom")

    nodes["outer"].runtime.step = broken
    recorder = Recorder(Rows(), wiring.record)
    outcome = execute(list(nodes.values()), GaussSeidel(), [recorder], scenario.n_ticks)
    assert not outcome.ok and outcome.message == "node 'outer' failed at t = 0.000 s: boom"


def test_an_error_outside_the_nodes_propagates(tmp_path):
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "observer", "duration = 0.1\n"))
    nodes = nodes_of(scenario)

    class Failing:
        def observe(self, tick):
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        execute(list(nodes.values()), GaussSeidel(), [Failing()], scenario.n_ticks)


@pytest.mark.slow
def test_the_in_process_master_needs_no_pythonfmu(tmp_path):
    import subprocess
    import sys

    scenario = derived_scenario(tmp_path, "nlc_5ms", "lean", "duration = 0.1\n")
    code = ("import sys; from cosim.master import run; from cosim.scenario import load_scenario; "
            f"r = run(load_scenario({str(scenario)!r}), 'inprocess', {str(tmp_path / 'out')!r}, plot=False, progress=False); "
            "assert r.ok, r.message; assert 'pythonfmu' not in sys.modules, 'pythonfmu imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)
