"""The checks of one TELEMETRY against the master's state (``docs/rig_protocol.md`` section 8, step 3).

:class:`TelemetryChecks` holds what the checks remember from tick to tick (the last counts,
the rig's clock, the streaks of lost commands and of a frozen sensor); the HIL master
(:mod:`cosim.hil.master`) and the bring-up check (:mod:`cosim.hil.bringup`) run the same
checks, so they stop on the same faults with the same messages.
"""

from __future__ import annotations

import math

from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.model import TWO_PI
from pendubot_fmu.plant.encoder import dac_volts, wrap_counts

from ..graph import Stop
from . import protocol
from .rig import MAX_LOST_COMMANDS, Reading, Rig, RigError

#: The master's period (us).
PERIOD_US = BASE_STEP * 1e6


def glitch_limits(max_phid: float, max_psid: float, bits: int) -> tuple[int, int]:
    """The largest physical change in one 5 ms tick of GetA (the arm) and GetB (pendulum minus arm), in counts.

    ``ceil(speed * 5 ms * 2^bits / 2 pi) + 1`` (one count of quantisation), with the arm's
    speed for GetA and the sum of both speeds for GetB.
    """
    per_rad = (1 << bits) / TWO_PI
    return (math.ceil(max_psid * BASE_STEP * per_rad) + 1, math.ceil((max_phid + max_psid) * BASE_STEP * per_rad) + 1)


def _latched(status: int) -> Stop:
    """The stop of a latched status: :attr:`Stop.RIG_FAULT` when RIG_FAULT or ENCODER_FAULT is among the
    latches (the rig's hardware), else :attr:`Stop.WATCHDOG`; both are said ``rig fault flag: status ...``."""
    if status & (protocol.STATUS_RIG_FAULT | protocol.STATUS_ENCODER_FAULT):
        return Stop.RIG_FAULT
    return Stop.WATCHDOG


class TelemetryChecks:
    """Status bits, ENABLED and the DAC echo, lost commands, the rig's clock, encoder range, glitches and a
    frozen sensor, in that order; the first failing check raises :class:`RigError`.

    Parameters
    ----------
    bits, dac_bits : int
        Encoder and DAC resolution (the scenario's plant).
    u_max : float
        DAC span (V).
    glitch : tuple of int
        :func:`glitch_limits` (counts per 5 ms of GetA, GetB).
    freeze_ticks : int
        Consecutive readings with unchanged counts under ``|u| >= freeze_volts`` that are a frozen sensor.
    freeze_volts : float
        (V).
    """

    def __init__(self, bits: int, dac_bits: int, u_max: float, glitch: tuple[int, int], freeze_ticks: int = 100, freeze_volts: float = 0.1):
        self.bits, self.dac_bits, self.u_max, self.glitch = bits, dac_bits, u_max, glitch
        self.freeze_ticks, self.freeze_volts = freeze_ticks, freeze_volts
        self.late_responses = 0
        self.frozen_for = 0
        self.lost_commands = 0
        self.last_counts: tuple[int, int] | None = None
        self.last_clock: tuple[int, int] | None = None
        self.last_tick = 0

    def check(self, reading: Reading, tick: int, rig: Rig) -> int:
        """Check ``reading`` (of tick ``tick``) against the last COMMAND ``rig`` sent.

        Returns
        -------
        int
            Ticks since the previous checked reading (1 for the first).

        Raises
        ------
        RigError
            Naming the fault.
        """
        tel = reading.frame
        if reading.response_ns > protocol.DEADLINE_US * 1000:
            self.late_responses += 1
        status = tel.status
        if status & ~protocol.STATUS_KNOWN:
            raise RigError(
                Stop.UNKNOWN_STATUS,
                f"status 0x{status:04x} ({protocol.status_names(status)}): protocol v2 defines 0x{protocol.STATUS_KNOWN:04x} only",
            )
        if status & protocol.STATUS_LATCHED:
            raise RigError(
                _latched(status),
                label=Stop.RIG_FAULT.value,
                detail=f"status 0x{status:04x} ({protocol.status_names(status & protocol.STATUS_LATCHED)})",
            )
        if status & protocol.STATUS_DAC_CLAMPED:
            raise RigError(Stop.DAC_CLAMPED, f"the rig clamped a code the master sent as {rig.dac}")
        if tel.cmd_seq == rig.cmd_seq:
            self.lost_commands = 0
            if rig.enabled and not status & protocol.STATUS_ENABLED:
                raise RigError(Stop.DRIVER_DISABLED, f"ENABLED bit clear after an enabling COMMAND (status 0x{status:04x})")
            if tel.dac != rig.dac:
                raise RigError(Stop.DAC_ECHO, f"the rig applies code {tel.dac}, the last COMMAND sent {rig.dac}")
        else:
            self.lost_commands += 1
            if self.lost_commands >= MAX_LOST_COMMANDS:
                raise RigError(
                    Stop.COMMANDS_LOST,
                    f"the rig's last accepted COMMAND is seq {tel.cmd_seq}, "
                    f"the master sent {rig.cmd_seq} ({self.lost_commands} ticks behind in a row; the rig "
                    f"counts {tel.rejected} rejected and {tel.foreign} foreign frames)",
                )
        rig_dt = 0
        if self.last_clock is not None:
            rig_dt = (tel.rig_time_us - self.last_clock[0]) & 0xFFFFFFFF
            bound = (reading.sent_ns - self.last_clock[1]) / 1000 + rig.timeout * 1e6 + 1000
            if rig_dt == 0 or rig_dt > bound:
                raise RigError(
                    Stop.RIG_CLOCK,
                    f"rig time advanced {rig_dt} us between two SAMPLEs "
                    f"{(reading.sent_ns - self.last_clock[1]) / 1000:.0f} us apart (frozen, replayed or "
                    f"foreign telemetry)",
                )
        self.last_clock = (tel.rig_time_us, reading.sent_ns)
        half = 1 << (self.bits - 1)
        counts = (tel.count_a, tel.count_b)
        for name, c in zip(("GetA", "GetB"), counts):
            if not -half <= c < half:
                raise RigError(Stop.ENCODER_FAULT, f"{name} = {c} outside {-half} .. {half - 1} ({self.bits}-bit encoder)")
        ticks_since = tick - self.last_tick if self.last_counts is not None else 1
        if self.last_counts is not None:
            # the links move at most at their maximum speed for the time between the two readings (the rig's
            # clock, checked above; at least one period)
            periods = max(rig_dt / PERIOD_US, 1.0)
            for i, name in enumerate(("GetA", "GetB")):
                jump = abs(wrap_counts(counts[i] - self.last_counts[i], self.bits))
                if jump > self.glitch[i] * periods:
                    speeds = "hil.max_psid" if i == 0 else "hil.max_phid + hil.max_psid"
                    raise RigError(
                        Stop.ENCODER_GLITCH,
                        f"{name} changed by {jump} counts in {rig_dt / 1000:.1f} ms (limit {self.glitch[i]} per 5 ms from {speeds})",
                    )
            if counts == self.last_counts and abs(dac_volts(rig.dac, self.dac_bits, self.u_max)) >= self.freeze_volts:
                self.frozen_for += 1
                if self.frozen_for >= self.freeze_ticks:
                    raise RigError(Stop.FROZEN_SENSOR, f"counts unchanged for {self.frozen_for} ticks under load")
            else:
                self.frozen_for = 0
        self.last_counts, self.last_tick = counts, tick
        return ticks_since
