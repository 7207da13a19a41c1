"""Static state-feedback outer loops: PD (3.6-3.7), NLC (3.8 / 5.3) and LQR (A.1).

All three stabilise the reduced internal dynamics (3.4) with ``lambda = -K eta``
and pass ``yref`` to the inner loop; they differ in the states fed back and in
the default gain design:

* PD: linearised states ``eta* = [J psi, J psid]`` (3.6), ``yref = -K eta*``
  directly (3.7); gains by pole placement at [-1, -1.5] by default, which is the
  report's ``yref = -0.0771 psi - 0.1285 psid``.
* NLC: nonlinear states (3.3) ``eta = [J sin(psi-phi), J psid cos(psi-phi) + J2 phid]``
  (optionally without the ``J2 phid`` term, eq. 5.3),
  ``yref = arcsin(sat(lambda))``; pole placement by default.
* LQR: the nonlinear states (3.3) with LQR gains (Table 5.6 candidate 5 by default).

Gains are designed at initialisation with python-control (see
:mod:`pendubot_fmu.controllers.design`): continuously when the block runs at the
5 ms base step, on the zero-order-hold model at ``h_sub`` otherwise
(``discretization = "auto"``), or as forced by ``discretization``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..blocks import BASE_STEP, Block, Var, real
from ..model import MODEL_PARAMETERS, PendubotParameters, internal_states
from . import design

#: The weights of an LQR or MPC design: a Table 5.6 candidate or explicit values (:func:`design.weights`).
WEIGHT_PARAMETERS = (
    Var("candidate", int, "", "Table 5.6 candidate 1-9 (Q = q I, R = 1); 0 uses q11, q12, q22, r", 5),
    real("q11", 10.0, "", "Q[0,0] when candidate = 0"),
    real("q12", 0.0, "", "Q[0,1] = Q[1,0] when candidate = 0"),
    real("q22", 10.0, "", "Q[1,1] when candidate = 0"),
    real("r", 1.0, "", "R when candidate = 0"),
)

#: How a gain design treats the sub-sampling period (shared by the outer loops and the full-state LQR).
DISCRETIZATION = Var(
    "discretization",
    str,
    "",
    "'auto' (discrete when period > 5 ms), 'continuous' or 'discrete'",
    "auto",
    choices=("auto", "continuous", "discrete"),
)

GAIN_PARAMETERS = (
    Var("gain_design", str, "", "'place' (poles pole1, pole2) or 'lqr' (candidate or q11, q12, q22, r)", "place", choices=("place", "lqr")),
    real("pole1", -1.0, "rad/s", "first continuous closed-loop pole for 'place'"),
    real("pole2", -1.5, "rad/s", "second continuous closed-loop pole for 'place'"),
    *WEIGHT_PARAMETERS,
    DISCRETIZATION,
)

SATURATION_PARAMETERS = (
    real("lambda_max", 0.7, "", "saturation of lambda = sin(yref) before arcsin", low=0.0, high=1.0, low_open=True, high_open=True),
)

STATE_INPUTS = (
    real("phi", 0.0, "rad", "pendulum angle"),
    real("phid", 0.0, "rad/s", "pendulum velocity"),
    real("psi", 0.0, "rad", "arm angle"),
    real("psid", 0.0, "rad/s", "arm velocity"),
)

OUTER_OUTPUTS = (
    real("yref", 0.0, "rad", "pendulum-angle reference for the inner loop"),
    real("lam", 0.0, "", "lambda = sin(yref) (for PD: the unsaturated linear law)"),
    real("eta1", 0.0, "kg.m2", "first internal state fed back"),
    real("eta2", 0.0, "kg.m2/s", "second internal state fed back"),
)


class StateFeedbackOuter(Block):
    """Common implementation of the static state-feedback outer loops."""

    feedthrough = True
    inputs = STATE_INPUTS
    outputs = OUTER_OUTPUTS
    #: Feed back the nonlinear internal states (3.3) instead of the linearised ones (3.6).
    nonlinear_states = True

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        self.h_sub = self.n_ticks * BASE_STEP
        mode = p["discretization"]
        discrete = mode == "discrete" or (mode == "auto" and self.n_ticks > 1)
        h = self.h_sub if discrete else None
        if p["gain_design"] == "place":
            self.design = design.place_design([p["pole1"], p["pole2"]], self.model.g2, h)
        else:
            self.design = design.lqr_design(*design.weights(p), self.model.g2, h)
        self.K1, self.K2 = (float(k) for k in np.asarray(self.design.K).ravel())

    def internal(self, phi: float, phid: float, psi: float, psid: float) -> tuple[float, float]:
        """The internal states this controller feeds back."""
        m = self.model
        if not self.nonlinear_states:
            return m.J * psi, m.J * psid
        return internal_states(m, phi, phid, psi, psid, not self.p.get("drop_phid", False))

    def advance(self, tick: int, u) -> tuple:
        eta1, eta2 = self.internal(u[0], u[1], u[2], u[3])
        lam = -self.K1 * eta1 - self.K2 * eta2
        if self.nonlinear_states:
            lmax = self.p["lambda_max"]
            lam = min(max(lam, -lmax), lmax)
            yref = math.asin(lam)
        else:
            yref = lam
        self.y = (yref, lam, eta1, eta2)
        return self.y


class PDOuter(StateFeedbackOuter):
    """PD outer loop on the linearised internal states (eqs. 3.6-3.7)."""

    type_name = "pd"
    model_name = "PendubotPD"
    description = "Outer loop PD on eta* = [J psi, J psid] (eqs. 3.6-3.7), gains by pole placement"
    nonlinear_states = False
    parameters = MODEL_PARAMETERS + GAIN_PARAMETERS


class NLCOuter(StateFeedbackOuter):
    """Nonlinear controller on the internal states of eq. 3.3 (eqs. 3.8, 5.3)."""

    type_name = "nlc"
    model_name = "PendubotNLC"
    description = "Outer loop NLC: lambda = -K eta(3.3), yref = arcsin(sat lambda) (eqs. 3.8, 5.3)"
    parameters = (
        MODEL_PARAMETERS
        + GAIN_PARAMETERS
        + SATURATION_PARAMETERS
        + (Var("drop_phid", bool, "", "drop the J2 phid term of eta2 (eq. 5.3, the report's implementation)", False),)
    )


class LQROuter(StateFeedbackOuter):
    """LQR on the internal states (Appendix A.1), weights of Table 5.6."""

    type_name = "lqr"
    model_name = "PendubotLQR"
    description = "Outer loop LQR on eta(3.3) (Appendix A.1), Table 5.6 weights, yref = arcsin(sat lambda)"
    parameters = (
        MODEL_PARAMETERS
        + tuple(dataclasses.replace(v, default="lqr") if v.name == "gain_design" else v for v in GAIN_PARAMETERS)
        + SATURATION_PARAMETERS
    )
