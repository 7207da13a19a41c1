"""The co-simulation kernel: nodes, wiring, activation on integer ticks, stepping algorithms, observers.

Every master stands on this module (the simulation master :mod:`cosim.master`, the
libcosim runner's limit check, the HIL master). It follows libcosim's split:

* a :class:`StepAlgorithm` decides which node steps when and on which inputs
  (:class:`GaussSeidel`: sample, compute, actuate in one tick; :class:`Jacobi`:
  libcosim's fixed-step exchange; :class:`RealTime`: another algorithm paced on
  absolute monotonic deadlines);
* an *observer* sees the graph at the sample point of every tick (``observe(tick)``):
  :class:`Recorder` writes a row, :class:`LimitCheck` stops the run on a violated limit;
* a *manipulator* overrides one input of a node when the node steps
  (``value_at(tick)``): the scenario's disturbances.

Time is an integer tick count of the base step (``t = tick / TICKS_PER_SECOND``). A
:class:`Node` publishes its outputs in ``pub``; a node that is not due holds them
(zero-order hold). See ``docs/master.md`` for the semantics of each algorithm.
"""

from __future__ import annotations

import enum
import graphlib
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND, tick_time


class Runtime(Protocol):
    """What the kernel needs of a node's runtime (:mod:`cosim.runtime`): outputs, values, a step."""

    outputs: list[str]
    pub: Sequence[Any]

    def step(self, tick: int, n_ticks: int, u: list) -> Sequence[Any]: ...

    def close(self) -> None: ...


class Sampler(Protocol):
    """A runtime that measures the world rather than computing it (the HIL master's rig): :class:`GaussSeidel`
    calls ``sample(tick)`` at the start of every tick and publishes what it returns; its ``step`` actuates."""

    def sample(self, tick: int) -> Sequence[Any]: ...


class Manipulator(Protocol):
    """Overrides one input of a node each time the node steps (libcosim's manipulator)."""

    def value_at(self, tick: int) -> float: ...


class Observer(Protocol):
    """Sees the graph at the sample point of every tick (libcosim's observer); may raise to stop the run."""

    def observe(self, tick: int) -> None: ...


class LossOfControl(RuntimeError):
    """A watched variable left its limit or a recorded value became NaN."""


class Terminated(RuntimeError):
    """A node asked to end the simulation (FMI 2.0 ``fmi2Discard`` with ``fmi2Terminated``, FMI 3.0
    ``terminateSimulation``): the run ends in order, with the rows so far."""


class Node:
    """A node of the graph in the tick loop: its runtime, period, inputs and published outputs.

    Parameters
    ----------
    name : str
        Node name (named in error messages).
    runtime : Runtime
        In-process block or FMU (:func:`cosim.runtime.open_runtime`), or a stand-in such as the rig.
    spec : cosim.scenario.Node
        The scenario's node: period ``n_ticks``, ``delay`` and the block class (inputs, feedthrough).
    """

    __slots__ = ("name", "runtime", "n", "delay", "u", "links", "manipulators", "pub", "pending", "feedthrough")

    def __init__(self, name: str, runtime: Runtime, spec):
        self.name = name
        self.runtime = runtime
        self.n: int = spec.n_ticks
        self.delay: int = spec.delay
        self.u: list = [v.default for v in spec.block_class.inputs]
        #: ``(input index, source node, output position)`` of every connection into this node
        self.links: list[tuple[int, Node, int]] = []
        #: ``(input index, manipulator)`` of every manipulated input
        self.manipulators: list[tuple[int, Manipulator]] = []
        self.pub: Sequence[Any] = runtime.pub
        self.pending: Sequence[Any] = runtime.pub
        self.feedthrough: bool = spec.block_class.feedthrough


def activate(node: Node, tick: int) -> None:
    """Step ``node`` at ``tick`` on the latest published outputs of its sources (Gauss-Seidel).

    The manipulators set their inputs after the connections; with ``delay = 1`` the result
    is published at the node's next activation.
    """
    u = node.u
    for j, src, pos in node.links:
        u[j] = src.pub[pos]
    for j, manipulator in node.manipulators:
        u[j] = manipulator.value_at(tick)
    y = node.runtime.step(tick, node.n, u)
    if node.delay:
        node.pub, node.pending = node.pending, y
    else:
        node.pub = y


@dataclass
class Wiring:
    """What :func:`wire` resolved: the recorded ``(node, output position)`` pairs and the limits."""

    record: list[tuple[Node, int]]
    limits: list[tuple[Node, int, float, str]] = field(default_factory=list)


def wire(scenario, nodes: dict[str, Node]) -> Wiring:
    """Connect ``nodes`` as ``scenario`` says: links, disturbances as manipulators, record, limits.

    Parameters
    ----------
    scenario : cosim.scenario.Scenario
        The graph.
    nodes : dict of str to Node
        A kernel node per scenario node.
    """
    positions = {name: {o: i for i, o in enumerate(n.runtime.outputs)} for name, n in nodes.items()}

    def input_index(port) -> int:
        return [v.name for v in scenario.nodes[port.node].block_class.inputs].index(port.variable)

    for src, dst in scenario.connections:
        nodes[dst.node].links.append((input_index(dst), nodes[src.node], positions[src.node][src.variable]))
    for dist in scenario.disturbances:
        nodes[dist.to.node].manipulators.append((input_index(dist.to), dist))
    record = [(nodes[p.node], positions[p.node][p.variable]) for p in scenario.record]
    limits = [(nodes[p.node], positions[p.node][p.variable], bound, str(p)) for p, bound in scenario.limits.items()]
    return Wiring(record, limits)


def execution_order(nodes: dict, connections: Iterable) -> list[str]:
    """Order in which the nodes step within a tick (:class:`graphlib.TopologicalSorter`).

    Nodes with direct feedthrough come first, in topological order of the connections
    between them (sample, compute, actuate; nodes that become ready together in
    declaration order); nodes without feedthrough (the plant) come last, so they
    integrate with the inputs computed in the same tick.

    Parameters
    ----------
    nodes : dict of str to cosim.scenario.Node
        The scenario's nodes, in declaration order.
    connections : iterable of (Port, Port)
        Source and destination of every connection.

    Raises
    ------
    ValueError
        On an algebraic loop between feedthrough nodes.
    """
    feed = [n for n, node in nodes.items() if node.block_class.feedthrough]
    feed_set = set(feed)
    sorter: graphlib.TopologicalSorter[str] = graphlib.TopologicalSorter({n: () for n in feed})
    for src, dst in connections:
        if src.node in feed_set and dst.node in feed_set:
            if src.node == dst.node:
                raise ValueError(f"algebraic loop: '{src}' feeds '{dst}' of the same feedthrough node")
            sorter.add(dst.node, src.node)
    try:
        sorter.prepare()
    except graphlib.CycleError as exc:
        raise ValueError(f"algebraic loop between feedthrough nodes {' -> '.join(exc.args[1])}") from None
    rank = {n: i for i, n in enumerate(feed)}
    order: list[str] = []
    while sorter.is_active():
        ready = sorted(sorter.get_ready(), key=rank.__getitem__)
        order.extend(ready)
        sorter.done(*ready)
    return order + [n for n, node in nodes.items() if not node.block_class.feedthrough]


class StepAlgorithm(ABC):
    """How the nodes step in one tick, and where in it the observers see the graph.

    :meth:`start` is called once with the nodes in execution order; :meth:`tick` once per
    tick ``0 .. n``, the last time with ``final`` (sample the end state, step nothing).
    ``current`` names the node being stepped (or None), for the error message of a failure.
    """

    __slots__ = ("current", "observers")
    name = ""

    def __init__(self) -> None:
        self.current: Node | None = None
        self.observers: list[Observer] = []

    @abstractmethod
    def start(self, nodes: Sequence[Node], observers: Sequence[Observer]) -> None:
        """Prepare for a run of ``nodes`` (in execution order) watched by ``observers``."""

    @abstractmethod
    def tick(self, tick: int, final: bool) -> None:
        """Run tick ``tick``."""


class GaussSeidel(StepAlgorithm):
    """Sample, compute, actuate: the nodes whose runtime is a :class:`Sampler` publish their sample,
    the due feedthrough nodes step in order on the latest outputs, the observers see the graph,
    then the due nodes without feedthrough (the plant, or the rig's actuation) step."""

    __slots__ = ("sampled", "feed", "lagged", "_observe")
    name = "gauss-seidel"

    def start(self, nodes, observers) -> None:
        self.sampled = [n for n in nodes if hasattr(n.runtime, "sample")]
        self.feed = [n for n in nodes if n.feedthrough]
        self.lagged = [n for n in nodes if not n.feedthrough]
        self.observers = list(observers)
        self._observe = [o.observe for o in self.observers]

    def tick(self, tick: int, final: bool) -> None:
        for node in self.sampled:
            self.current = node
            node.pub = node.runtime.sample(tick)
        for node in self.feed:
            self.current = node
            if tick % node.n == 0:
                activate(node, tick)
        self.current = None
        for observe in self._observe:
            observe(tick)
        if not final:
            for node in self.lagged:
                self.current = node
                if tick % node.n == 0:
                    activate(node, tick)
            self.current = None


class Jacobi(StepAlgorithm):
    """libcosim's fixed-step algorithm: the observers see the graph, every due node steps on the
    inputs of the last exchange, a step's outputs are published at its end, then the outputs are
    exchanged (a connection between nodes of periods ``n`` and ``m`` ticks every ``lcm(n, m)``).
    A node's ``delay = 1`` is what this algorithm does anyway (a step's result is published at
    its end, one period later), so it is not applied a second time."""

    __slots__ = ("nodes", "exchanges")
    name = "jacobi"

    def start(self, nodes, observers) -> None:
        self.nodes = list(nodes)
        self.observers = list(observers)
        self.exchanges = [(node.u, j, src, pos, math.lcm(src.n, node.n)) for node in self.nodes for j, src, pos in node.links]
        self.exchange(0)

    def exchange(self, counter: int) -> None:
        """Copy the outputs of every connection due at step ``counter`` into its destination's inputs."""
        for u, j, src, pos, every in self.exchanges:
            if counter % every == 0:
                u[j] = src.pub[pos]

    def tick(self, tick: int, final: bool) -> None:
        for observer in self.observers:
            observer.observe(tick)
        if final:
            return
        for node in self.nodes:
            self.current = node
            if tick % node.n == 0:
                u = node.u
                for j, manipulator in node.manipulators:
                    u[j] = manipulator.value_at(tick)
                node.pending = node.runtime.step(tick, node.n, u)
        self.current = None
        for node in self.nodes:  # a step's outputs belong to its end
            if (tick + 1) % node.n == 0:
                node.pub = node.pending
        self.exchange(tick + 1)


def sleep_until(target_ns: int) -> None:
    """Wait until ``time.monotonic_ns()`` reaches ``target_ns``: a sleep, then a short spin."""
    remaining = target_ns - time.monotonic_ns()
    if remaining > 300_000:
        time.sleep((remaining - 200_000) / 1e9)
    while time.monotonic_ns() < target_ns:
        pass


class RealTime(StepAlgorithm):
    """Another algorithm paced on absolute monotonic deadlines: tick ``k`` starts at ``t0 + k * period``.

    Parameters
    ----------
    inner : StepAlgorithm
        What runs in each tick (by default :class:`GaussSeidel`).
    period_ns : int
        Tick period (the base step).

    keep : bool
        Keep every tick's start-time error (ns) in ``lateness`` (else only the last one, for runs of
        unbounded length); :meth:`overran` tells whether the tick that just ran ended after the next
        deadline.
    """

    __slots__ = ("inner", "period_ns", "t0", "lateness", "keep")
    name = "real-time"

    def __init__(self, inner: StepAlgorithm | None = None, period_ns: int = round(BASE_STEP * 1e9), keep: bool = True):
        super().__init__()
        self.inner = inner if inner is not None else GaussSeidel()
        self.period_ns = period_ns
        self.keep = keep
        self.t0 = 0
        self.lateness: list[int] = []

    def start(self, nodes, observers) -> None:
        self.inner.start(nodes, observers)
        self.t0 = time.monotonic_ns() + self.period_ns
        self.lateness = []

    def deadline(self, tick: int) -> int:
        """Monotonic time (ns) at which tick ``tick`` starts."""
        return self.t0 + tick * self.period_ns

    def wait(self, tick: int) -> int:
        """Sleep until the deadline of ``tick``; return the start time (ns)."""
        target = self.deadline(tick)
        sleep_until(target)
        now = time.monotonic_ns()
        if self.keep:
            self.lateness.append(now - target)
        else:
            self.lateness = [now - target]
        return now

    def overran(self, tick: int) -> bool:
        """True when ``tick`` ended after the deadline of the next tick."""
        return time.monotonic_ns() > self.deadline(tick + 1)

    def tick(self, tick: int, final: bool) -> None:
        self.wait(tick)
        try:
            self.inner.tick(tick, final)
        finally:
            self.current = self.inner.current


class Recorder:
    """Observer: one row per tick, ``[t, value...]`` of the recorded outputs, written to ``sink``.

    Parameters
    ----------
    sink : object with ``write(row)``
        E.g. :class:`cosim.results.CsvRecorder`.
    record : list of (Node, int)
        The recorded outputs (:attr:`Wiring.record`).
    """

    __slots__ = ("sink", "record", "row", "_write")

    def __init__(self, sink, record: list[tuple[Node, int]]):
        self.sink = sink
        self.record = record
        self.row: list = []
        self._write = sink.write

    def observe(self, tick: int) -> None:
        row = [tick / TICKS_PER_SECOND]
        row.extend([node.pub[pos] for node, pos in self.record])
        self._write(row)
        self.row = row


class LimitCheck:
    """Observer: :class:`LossOfControl` when a watched value leaves its bound or a row holds NaN or +-inf.

    Parameters
    ----------
    limits : list of (source, int, float, str)
        ``(source, position, bound, name)``: the value is ``source.pub[position]`` (a node's
        published outputs, or any object with ``pub``, e.g. a row of another master).
    rows : object with ``row``
        The row whose values must be finite (the :class:`Recorder` of the run).
    """

    __slots__ = ("limits", "rows")

    def __init__(self, limits: list[tuple[Any, int, float, str]], rows):
        self.limits = limits
        self.rows = rows

    def observe(self, tick: int) -> None:
        for source, pos, bound, name in self.limits:
            value = source.pub[pos]
            if not abs(value) <= bound:
                raise LossOfControl(f"loss of control at t = {tick_time(tick):.3f} s: |{name}| = {abs(value):.4g} > {bound:.4g}")
        row = self.rows.row
        total = sum(row)
        if total - total != 0.0:  # NaN or +-inf somewhere (or an overflow of the sum)
            bad = next((value for value in row if not math.isfinite(value)), None)
            if bad is not None:
                raise LossOfControl(f"loss of control at t = {tick_time(tick):.3f} s: a recorded value is NaN or infinite ({bad})")


class Stop(enum.Enum):
    """Why a run ended: the typed reason behind :attr:`Outcome.message`."""

    #: Every tick ran.
    COMPLETED = "completed"
    #: :class:`LossOfControl`: a watched variable left its limit, or a recorded value became NaN or infinite.
    LOSS_OF_CONTROL = "loss of control"
    #: A node raised while it stepped (``node 'x' failed at t = ...``).
    NODE_FAILED = "node failed"
    #: A node asked to end the run (FMI ``fmi2Terminated`` / ``terminateSimulation``): ended in order.
    TERMINATED = "terminated"

    # The HIL master's stops (:mod:`cosim.hil`): each ends at 0 V with the motor disabled; the value is
    # the label its message starts with (docs/hil.md, "The run's report"). A HIL loss of control is
    # LOSS_OF_CONTROL, an exception in a controller node NODE_FAILED.

    #: No valid TELEMETRY within the sensor timeout (a silent or slow link).
    SENSOR_TIMEOUT = "sensor timeout"
    #: Damaged frames only, in one exchange (a blind tick, or a stop where no blind tick is allowed).
    CRC_ERROR = "CRC error"
    #: ``max_blind`` consecutive blind ticks.
    CRC_ERRORS = "too many CRC errors"
    #: More consecutive ticks past their deadline than allowed.
    OVERRUNS = "overruns"
    #: The link itself failed (an OSError of the port or socket).
    LINK_ERROR = "rig I/O error"
    #: A serial write that did not finish within its timeout (the master or the port stalled).
    WRITE_TIMEOUT = "write timeout"
    #: SIGINT, SIGTERM, or the operator's ``q`` at a prompt.
    INTERRUPTED = "interrupted"
    #: The rig reports its watchdog fired (the WATCHDOG status bit): it went without a COMMAND too long.
    WATCHDOG = "watchdog"
    #: The rig reports RIG_FAULT or ENCODER_FAULT latched (driver, supply, limit switch, encoder).
    RIG_FAULT = "rig fault flag"
    #: The status word has bits protocol v2 does not define.
    UNKNOWN_STATUS = "unknown status bits"
    #: The rig clamped a DAC code.
    DAC_CLAMPED = "DAC clamped"
    #: ENABLED clear after an enabling COMMAND.
    DRIVER_DISABLED = "motor driver not enabled"
    #: The rig applies another code than the last COMMAND's.
    DAC_ECHO = "DAC echo"
    #: The rig fell behind the COMMANDs sent for several ticks in a row.
    COMMANDS_LOST = "commands lost"
    #: The rig's clock did not advance, or advanced more than the time between two SAMPLEs allows.
    RIG_CLOCK = "rig clock"
    #: An encoder count outside the encoder's range.
    ENCODER_FAULT = "encoder fault"
    #: An encoder count jumped further than the scenario's maximum speeds allow.
    ENCODER_GLITCH = "encoder glitch"
    #: The counts did not change for ``freeze_ticks`` ticks under load.
    FROZEN_SENSOR = "frozen sensor"
    #: A filtered velocity beyond the scenario's ``hil.max_phid`` / ``hil.max_psid``.
    IMPLAUSIBLE_VELOCITY = "implausible velocity"
    #: The supervisor node's safe stop (it lost the pendulum).
    SAFE_STOP = "supervisor safe stop"
    #: ``pendubot rig-check``'s motor stage: the arm left its limit.
    ARM_LIMIT = "arm limit"


@dataclass(frozen=True)
class Outcome:
    """How a run ended: ``ticks`` run (the last row is at ``tick_time(ticks)``), the reason and its message."""

    ticks: int
    reason: Stop
    message: str

    @property
    def ok(self) -> bool:
        """True when the run ended in order: every tick ran, or a node asked to terminate."""
        return self.reason in (Stop.COMPLETED, Stop.TERMINATED)

    @property
    def lost(self) -> bool:
        """True when the run stopped on a loss of control."""
        return self.reason is Stop.LOSS_OF_CONTROL

    @property
    def t_end(self) -> float:
        """Time (s) of the last tick run."""
        return tick_time(self.ticks)


def execute(
    nodes: Sequence[Node],
    algorithm: StepAlgorithm,
    observers: Sequence[Observer],
    n_ticks: int,
    progress: Callable[[int], Any] | None = None,
) -> Outcome:
    """Run ticks ``0 .. n_ticks`` of ``nodes`` (in execution order) with ``algorithm``.

    Parameters
    ----------
    nodes : sequence of Node
        Wired nodes in execution order.
    algorithm : StepAlgorithm
        Gauss-Seidel, Jacobi or real-time.
    observers : sequence of Observer
        Called at the sample point of every tick, in order.
    n_ticks : int
        Ticks to run; the last call samples the end state.
    progress : callable, optional
        Called with 200 after every 200 ticks.

    Returns
    -------
    Outcome
        Not ok after :class:`LossOfControl` or an exception in a node (``node 'x' failed at
        t = ...``); ok with ``terminated by node 'x' at t = ...`` when a node raised
        :class:`Terminated` in its step from ``t``; an exception raised outside any node is not the
        graph's and propagates.
    """
    algorithm.start(nodes, observers)
    step = algorithm.tick
    tick = 0
    try:
        if progress is None:
            for tick in range(n_ticks):
                step(tick, False)
        else:
            for tick in range(n_ticks):
                step(tick, False)
                if tick % 200 == 199:
                    progress(200)
        tick = n_ticks
        step(tick, True)
    except LossOfControl as exc:
        return Outcome(tick, Stop.LOSS_OF_CONTROL, str(exc))
    except Terminated:
        node = algorithm.current
        return Outcome(tick, Stop.TERMINATED, f"terminated by node '{node.name if node else '?'}' at t = {tick_time(tick):.3f} s")
    except Exception as exc:
        node = algorithm.current
        if node is None:
            raise
        return Outcome(tick, Stop.NODE_FAILED, f"node '{node.name}' failed at t = {tick_time(tick):.3f} s: {exc}")
    return Outcome(n_ticks, Stop.COMPLETED, "completed")


ALGORITHMS: dict[str, type[StepAlgorithm]] = {GaussSeidel.name: GaussSeidel, Jacobi.name: Jacobi}
