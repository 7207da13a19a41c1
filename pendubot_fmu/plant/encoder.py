"""Encoder and DAC conventions of the rig (report chapter 5).

``GetA`` reads the arm encoder: 0 when the arm points straight down.
``GetB`` reads the relative encoder: 0 when arm and pendulum are aligned.
Both are ``bits``-bit counters ranging over ``[-2^(bits-1), 2^(bits-1) - 1]``
(14 bits: -8192..8191). ``DAout`` maps -5..+5 V to the 12-bit codes -2048..2047.
This module is the one place of the rig's scaling: the plant, the rig emulator and the
HIL master convert counts and codes with it.
"""

from __future__ import annotations

import math

from ..model import TWO_PI, wrap

#: The rig: 14-bit encoders, a 12-bit DAC over +-5 V (report chapter 5).
RIG_ENCODER_BITS = 14
RIG_DAC_BITS = 12
RIG_U_MAX = 5.0


def wrap_counts(count: int, bits: int) -> int:
    """A count wrapped to the ``bits``-bit range ``[-2^(bits-1), 2^(bits-1) - 1]``."""
    half = 1 << (bits - 1)
    return (count + half) % (half << 1) - half


def angle_to_counts(angle: float, bits: int) -> int:
    """Quantise an angle (rad) to a wrapped ``bits``-bit encoder count (nearest count)."""
    return wrap_counts(math.floor(angle * (1 << bits) / TWO_PI + 0.5), bits)


def encoder_counts(phi: float, psi: float, bits: int) -> tuple[int, int]:
    """Encoder readings ``(GetA, GetB)`` of the absolute angles ``phi``, ``psi`` (rad, 0 upright)."""
    return angle_to_counts(psi - math.pi, bits), angle_to_counts(phi - psi, bits)


def counts_to_angles(count_a: int, count_b: int, bits: int) -> tuple[float, float]:
    """Decode ``(GetA, GetB)`` into ``(phi, psi)`` in [-pi, pi) (rad, 0 upright)."""
    res = TWO_PI / (1 << bits)
    psi = wrap(count_a * res, from_down=True)
    return wrap(psi + count_b * res), psi


def dac_code(volts: float, bits: int = RIG_DAC_BITS, u_max: float = RIG_U_MAX, clip: bool = True) -> int:
    """``DAout``: the code of ``volts`` on a ``bits``-bit DAC spanning [-u_max, u_max).

    With ``clip`` the code is limited to the DAC range (-2^(bits-1) .. 2^(bits-1) - 1).
    """
    half = 1 << (bits - 1)
    code = math.floor(volts / u_max * half + 0.5)
    return min(max(code, -half), half - 1) if clip else code


def dac_volts(code: int, bits: int = RIG_DAC_BITS, u_max: float = RIG_U_MAX) -> float:
    """Voltage produced by a DAC ``code`` (by default the rig's: ``code * 5 / 2048``)."""
    return code * u_max / (1 << (bits - 1))
