"""Encoder and DAC conventions of the rig (report chapter 5).

``GetA`` reads the arm encoder: 0 when the arm points straight down.
``GetB`` reads the relative encoder: 0 when arm and pendulum are aligned.
Both are ``bits``-bit counters ranging over ``[-2^(bits-1), 2^(bits-1) - 1]``
(14 bits: -8192..8191). ``DAout`` maps -5..+5 V to the 12-bit codes -2048..2047.
"""
from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def angle_to_counts(angle: float, bits: int) -> int:
    """Quantise an angle (rad) to a wrapped ``bits``-bit encoder count (nearest count)."""
    n = 1 << bits
    half = n >> 1
    c = math.floor(angle * n / TWO_PI + 0.5)
    return (c + half) % n - half


def encoder_counts(phi: float, psi: float, bits: int) -> tuple[int, int]:
    """Encoder readings ``(GetA, GetB)`` of the absolute angles ``phi``, ``psi`` (rad, 0 upright)."""
    return angle_to_counts(psi - math.pi, bits), angle_to_counts(phi - psi, bits)


def counts_to_angles(count_a: int, count_b: int, bits: int) -> tuple[float, float]:
    """Decode ``(GetA, GetB)`` into ``(phi, psi)`` in [-pi, pi) (rad, 0 upright)."""
    res = TWO_PI / (1 << bits)
    psi = (count_a * res) % TWO_PI - math.pi
    phi = (psi + count_b * res + math.pi) % TWO_PI - math.pi
    return phi, psi


def dac_code(volts: float, bits: int, u_max: float, clip: bool = True) -> int:
    """``DAout``: the code of ``volts`` on a ``bits``-bit DAC spanning [-u_max, u_max).

    With ``clip`` the code is limited to the DAC range (-2^(bits-1) .. 2^(bits-1) - 1).
    """
    half = 1 << (bits - 1)
    code = math.floor(volts / u_max * half + 0.5)
    return min(max(code, -half), half - 1) if clip else code


def dac_volts(code: int, bits: int, u_max: float) -> float:
    """Voltage produced by a DAC ``code``."""
    return code * u_max / (1 << (bits - 1))
