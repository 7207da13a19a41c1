"""Designs reproduce the report's printed numbers (PD gains, Tables 5.3, 5.4, 5.6)."""

import numpy as np
import pytest

from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.controllers import design

G2 = 0.36
J = 0.0185


def printed(value, text: str, units: float = 0.52) -> bool:
    """``value`` equals ``text`` to its printed digits: within half a unit of the last digit (plus 2 % of
    it for the report's own rounding of already rounded figures), or ``units`` of it where stated."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= units * 10.0**-decimals


def test_pd_gains_of_section_5_2():
    d = design.place_design([-1.0, -1.5], G2)
    k = d.K * J
    assert printed(k[0], "0.0771") and printed(k[1], "0.1285")


TABLE_5_4 = [  # h_sub, s-poles, s-gains, z-poles, z-gains
    (0.2, (-1, -1.5), ("4.17", "6.94"), ("0.82", "0.74"), ("3.26", "5.79")),
    (0.3, (-1, -1.5), ("4.17", "6.94"), ("0.74", "0.64"), ("2.90", "5.32")),
    (0.4, (-1, -1.5), ("4.17", "6.94"), ("0.67", "0.55"), ("2.58", "4.91")),
    (0.2, (-1, -1), ("2.78", "5.56"), ("0.82", "0.82"), ("2.28", "4.81")),
    (0.3, (-1, -1), ("2.78", "5.56"), ("0.74", "0.74"), ("2.07", "4.49")),
    (0.4, (-1, -1), ("2.78", "5.56"), ("0.67", "0.67"), ("1.89", "4.20")),
]


@pytest.mark.parametrize("h_sub, poles, s_gains, z_poles, z_gains", TABLE_5_4)
def test_table_5_4(h_sub, poles, s_gains, z_poles, z_gains):
    cont = design.place_design(poles, G2)
    disc = design.place_design(poles, G2, h_sub)
    assert all(printed(k, t) for k, t in zip(cont.K, s_gains)), cont.K
    assert all(printed(k, t) for k, t in zip(disc.K, z_gains)), disc.K
    assert sorted(np.round(disc.poles.real, 6)) == pytest.approx(sorted(float(z) for z in z_poles), abs=0.0052)
    assert disc.discrete and not cont.discrete


TABLE_5_6 = {  # candidate: (P11, P12, P22, poles)
    1: ("1.49", "1.96", "5.85", ("-0.38", "0.33")),
    2: ("2.56", "2.78", "7.11", ("-0.46", "0.38")),
    3: ("4.44", "3.93", "8.72", ("-0.57", "0.44")),
    4: ("9.33", "6.21", "11.6", ("-0.75", "0.49")),
    5: ("16.6", "8.79", "14.6", ("-0.95", "0.50")),
    6: ("36.3", "13.9", "20.2", ("-1.31", "0.30")),
    7: ("66.8", "19.6", "26.2", ("-1.11", "-2.29")),
    8: ("96.1", "24.1", "30.8", ("-1.06", "-2.93")),
    9: ("125", "27.8", "34.6", ("-1.05", "-3.45")),
}


#: The one printed figure that is not the rounding of the Riccati solution: candidate 5's
#: P12 is 8.7841 (8.78), printed 8.79; allowed 0.7 units of its last digit, all else 0.52.
P12_UNITS = {5: 0.7}


@pytest.mark.parametrize("candidate", sorted(TABLE_5_6))
def test_table_5_6(candidate):
    p11, p12, p22, poles = TABLE_5_6[candidate]
    Q, R = design.candidate_weights(candidate)
    d = design.lqr_design(Q, R, G2)
    units = P12_UNITS.get(candidate, 0.52)
    assert printed(d.P[0, 0], p11) and printed(d.P[1, 1], p22)
    assert printed(d.P[0, 1], p12, units) and printed(d.P[1, 0], p12, units)
    if candidate <= 6:  # complex pair re +- im
        pole = d.poles[np.argmax(d.poles.imag)]
        assert printed(pole.real, poles[0]) and printed(pole.imag, poles[1])
    else:
        assert sorted(d.poles.real, reverse=True)[0] == pytest.approx(float(poles[0]), abs=0.0052)
        assert sorted(d.poles.real)[0] == pytest.approx(float(poles[1]), abs=0.0052)
    # eq. 3.10: the terminal weight is the continuous Riccati solution: K = R^-1 B' P
    assert d.K == pytest.approx(np.array([0.0, G2]) @ d.P / R)


def test_discrete_lqr_uses_dlqr_on_the_zoh_model():
    d = design.lqr_design(10 * np.eye(2), 1.0, G2, 0.2)
    sys = design.discrete_model(G2, 0.2)
    cl = np.linalg.eigvals(sys.A - sys.B @ d.K.reshape(1, 2))
    assert d.discrete and np.all(np.abs(cl) < 1.0)
    assert np.sort_complex(cl) == pytest.approx(d.poles)


TABLE_5_3 = [
    (0.1, 0.2, "1.6835"),
    (0.1, 0.3, "1.2487"),
    (0.1, 0.4, "1.1008"),
    (0.05, 0.2, "1.1008"),
    (0.05, 0.3, "1.0177"),
    (0.05, 0.4, "1.0030"),
]


@pytest.mark.parametrize("eps, h_sub, gain", TABLE_5_3)
def test_ffgain_table_5_3(eps, h_sub, gain):
    assert printed(design.ffgain(eps, h_sub), gain)


def test_settling_time_eq_5_15():
    assert printed(design.settling_time(1.0), "5.8339")


@pytest.mark.parametrize(
    "Q, R, field", [([[1, 0], [0, -1]], 1.0, "Q"), ([[1, 2], [0, 1]], 1.0, "Q"), ([[1, 0], [0, 1]], 0.0, "R"), ([[1, 0, 0]], 1.0, "Q")]
)
def test_bad_weights(Q, R, field):
    with pytest.raises(ParameterError) as err:
        design.lqr_design(Q, R, G2)
    assert err.value.field == field


def test_unknown_candidate_and_unstable_poles():
    with pytest.raises(ParameterError, match="candidate"):
        design.candidate_weights(10)
    with pytest.raises(ParameterError, match="poles"):
        design.place_design([1.0, -1.0], G2)


def test_timescale_checks_of_eqs_5_17_and_5_18():
    assert design.timescale_warnings([-1.0, -1.5], 0.05, 0.2) == []
    fast = design.timescale_warnings([-5.0, -1.0], 0.05, 0.005)  # |p| = 5 > 1/(5 eps) = 4
    assert len(fast) == 1 and "eq. 5.17" in fast[0]
    slow_sampling = design.timescale_warnings([-1.0, -1.5], 0.05, 0.6)  # omega_n h_sub = 0.9
    assert len(slow_sampling) == 1 and "eq. 5.18" in slow_sampling[0]
    assert design.timescale_warnings([-1.0, -1.5], 0.05, 0.005) == []  # not sub-sampled: 5.18 does not apply


def test_design_command_prints_the_tables(capsys):
    from pendubot.cli import main

    assert main(["design", "--h-sub", "0.2", "0.6", "--eps", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "16.604     8.784    14.585" in out  # Table 5.6, candidate 5
    assert "[ 3.263,  5.791]" in out  # Table 5.4, h_sub = 0.2
    assert "1.1008" in out and "0.2917" in out  # Table 5.3, eq. 5.15
    assert "WARNING: eq. 5.18 violated" in out  # h_sub = 0.6
    assert main(["design", "--candidate", "12"]) == 2
