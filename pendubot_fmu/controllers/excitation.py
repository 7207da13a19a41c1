"""Excitation source of the identification experiments: an open-loop voltage with an arm guard.

The voltage is a multi-sine, a linear chirp or a pulse (:mod:`pendubot_fmu.signals`) of the
block's time ``t = tick / 200 s`` (integer ticks). A guard drives 0 V while the arm is
farther than ``psi_bound`` from its rest angle ``psi_rest`` (default: hanging down, pi), so
the excitation never pushes the arm farther out; the ``excursion`` output
``|wrap(psi - psi_rest)|`` is what a scenario's ``[limits]`` bounds (a loss of control in
simulation, a safety stop at 0 V on the rig). See docs/identification.md.
"""
from __future__ import annotations

import math

from ..blocks import Block, ParameterError, Var, real, tick_time
from ..model import POSITIVE, clamp_voltage, wrap
from ..signals import chirp, multisine

KINDS = ("multisine", "chirp", "pulse")


class Excitation(Block):
    """Open-loop excitation voltage for system identification, cut while the arm is out of bounds."""

    type_name = "excitation"
    model_name = "PendubotExcitation"
    description = "Identification excitation (multi-sine, chirp or pulse voltage) with an arm-excursion guard"
    feedthrough = True
    parameters = (
        Var("kind", str, "", "'multisine' (Schroeder phases), 'chirp' (linear sweep) or 'pulse'", "multisine",
            choices=KINDS),
        real("amplitude", 1.2, "V", "multisine: RMS of the sum; chirp and pulse: peak voltage", low=0.0),
        real("f_low", 0.6, "Hz", "lowest frequency (multisine, chirp)", low=0.0),
        real("f_high", 3.0, "Hz", "highest frequency (multisine, chirp)", **POSITIVE),
        real("f_step", 0.2, "Hz", "frequency spacing of the multisine", **POSITIVE),
        real("start", 0.0, "s", "time the excitation starts", low=0.0),
        real("length", 40.0, "s", "how long the excitation lasts (the chirp's sweep time, the pulse's width)",
             **POSITIVE),
        real("psi_rest", math.pi, "rad", "the arm's rest angle (pi: hanging down)"),
        real("psi_bound", 1.2, "rad", "0 V while abs(wrap(psi - psi_rest)) exceeds this", low=0.0, high=math.pi,
             low_open=True),
        real("u_max", 5.0, "V", "voltage clamp", **POSITIVE),
    )
    inputs = (real("psi", 0.0, "rad", "measured arm angle"),)
    outputs = (
        real("u", 0.0, "V", "excitation voltage (0 while the guard acts), clamped to +-u_max"),
        real("excursion", 0.0, "rad", "abs(wrap(psi - psi_rest)): the arm's distance from its rest angle"),
    )

    def setup(self) -> None:
        p = self.p
        if p["kind"] != "pulse" and p["f_low"] > p["f_high"]:
            raise ParameterError("f_low", f"must be <= f_high ({p['f_high']:g} Hz) (got {p['f_low']:g})")

    def voltage(self, t: float) -> float:
        """The excitation voltage at time ``t`` (s) before the guard and the clamp."""
        p = self.p
        tau = t - p["start"]
        if tau < 0.0 or tau > p["length"]:
            return 0.0
        if p["kind"] == "multisine":
            return multisine(tau, p["amplitude"], p["f_low"], p["f_high"], p["f_step"])
        if p["kind"] == "chirp":
            return chirp(tau, p["amplitude"], p["f_low"], p["f_high"], p["length"])
        return p["amplitude"] if tau < p["length"] else 0.0

    def advance(self, tick: int, u) -> tuple:
        p = self.p
        excursion = abs(wrap(u[0] - p["psi_rest"]))
        volts = 0.0 if excursion > p["psi_bound"] else clamp_voltage(self.voltage(tick_time(tick)), p["u_max"])
        self.y = (volts, excursion)
        return self.y
