"""Predictive outer loops: MPC-1, MPC-2 (report 3.4.3, 5.4) and the nonlinear MPC (Appendix A.2).

The blocks: their parameters, weights (Table 5.6, A.12), terminal weight (eq. 3.10),
budgets and step 0. The prediction models, costs and gradients are in
:mod:`.prediction`, the report's quasi-Newton solver in :mod:`.quasi_newton`.
``solver = "exact"`` of the linear MPCs solves ``H lambda = -F eta0`` instead (the
linear-quadratic optimum, or the root of the report's gradient map).

Step 0: the prediction starts from the state at the moment the result is applied:
the current state, or, with ``delay = 1``, the state one sub-sampling period ahead
predicted with the ``lambda`` applied meanwhile (docs/report_notes.md item 12).
"""

from __future__ import annotations

import dataclasses
import math
from abc import abstractmethod

import control
import numpy as np

from ..blocks import BASE_STEP, Block, ParameterError, Var, real
from ..model import MODEL_PARAMETERS, POSITIVE, PendubotParameters, internal_states
from . import design
from .gauss_newton import RealTimeIteration
from .outer import OUTER_OUTPUTS, SATURATION_PARAMETERS, STATE_INPUTS, WEIGHT_PARAMETERS
from .prediction import LinearPredictor, NonlinearPredictor, lambda_pieces
from .quasi_newton import quasi_newton

MPC_WEIGHT_PARAMETERS = WEIGHT_PARAMETERS + (
    Var(
        "terminal",
        str,
        "",
        "terminal weight P: 'riccati' (continuous ARE, eq. 3.10) or 'explicit' (p11, p12, p22)",
        "riccati",
        choices=("riccati", "explicit"),
    ),
    real("p11", 0.0, "", "P[0,0] when terminal = 'explicit'"),
    real("p12", 0.0, "", "P[0,1] = P[1,0] when terminal = 'explicit'"),
    real("p22", 0.0, "", "P[1,1] when terminal = 'explicit'"),
)

#: Most prediction steps ``horizon / h_pred``. Initialisation integrates the sensitivities once per step
#: (about 5 us each: 10 ms for 2000) and keeps 2000 x 2 x (2 + n_lambda) doubles; the nonlinear MPC and the
#: constrained MPC work per step on every call, bounded below. The report's longest prediction is
#: 2 x 0.6 s / 5 ms = 240 steps.
MAX_PREDICTION_STEPS = 2000
#: Linear MPC (MPC-1, MPC-2): most quasi-Newton iterations per 5 ms tick of the period. One MPC-2
#: iteration costs about 4.8 us (two lambdas; MPC-1 about 0.6 us), measured with every iteration used
#: (tol = 1e-300) on the 2-core build machine under load: 500 iterations take 2.4 ms, half of one tick.
LINEAR_ITERATIONS_PER_TICK = 500
#: Nonlinear MPC: most ``max_iter * horizon / h_pred`` per second of the period. One iteration costs
#: about 40 us per prediction step (gradient with sensitivities plus the line-search costs, RK4), measured
#: like the above: 25000 per second fills the period. The shipped nlmpc scenarios use 8000 per 0.4 s and
#: 14400 per 0.6 s.
NLMPC_WORK_PER_SECOND = 25_000
#: Nonlinear MPC with ``solver = "rti"``: most ``newton_steps * (horizon / h_pred + NEWTON_PASS_OVERHEAD)`` per
#: second of the period. One Gauss-Newton pass (RK4 with the sensitivities to lambda and to the initial state, the
#: 2x2 solves and the box QP) costs about 3.5 us per prediction step plus 15 us, measured on the 2-core build
#: machine, and up to 3x that with the machine loaded by other jobs (load average 13): 40000 per second keeps a
#: call within half its period even then. The shipped nlmpc_5ms uses 2 x (20 + 5) = 50 per 5 ms.
NEWTON_WORK_PER_SECOND = 40_000
#: The fixed part of one Gauss-Newton pass, in prediction steps.
NEWTON_PASS_OVERHEAD = 5
#: Static cap on every ``max_iter`` (the per-period rules of each block are tighter).
MAX_ITER = 1_000_000

HORIZON_PARAMETERS = (
    real("horizon", 0.0, "s", "prediction horizon T; 0 selects n_lambda * period (MPC-1: h_sub, MPC-2: 2 h_sub)", low=0.0),
    real("h_pred", BASE_STEP, "s", f"prediction step; horizon / h_pred at most {MAX_PREDICTION_STEPS} steps", low=0.0, low_open=True),
    Var("integrator", str, "", "prediction integrator (section 5.4.2)", "euler", choices=("euler", "rk4")),
    Var(
        "solver",
        str,
        "",
        "'quasi-newton' (section 5.4.1) or 'exact' (closed-form optimum)",
        "quasi-newton",
        choices=("quasi-newton", "exact"),
    ),
    Var(
        "max_iter",
        int,
        "",
        f"iteration budget per call (report: 20 per 5 ms, 175 per 25 ms); at most {LINEAR_ITERATIONS_PER_TICK} per 5 ms of the period",
        20,
        low=1,
        high=MAX_ITER,
    ),
    real("tol", 1e-12, "", "stop when the gradient norm is below this (>= 1e-15: the rounding of the gradient)", low=1e-15),
    Var("delay", int, "", "1 when the result is applied one period later (set by the master from the node)", 0, low=0, high=1),
)

FFGAIN_PARAMETERS = (
    real("ffgain", 1.0, "", "feed-forward gain on yref (eq. 5.16); 0 computes it from eps and the period", low=0.0),
    real("eps", 0.05, "s", "inner-loop eps used by eq. 5.16 when ffgain = 0", **POSITIVE),
)

MPC_OUTPUTS: tuple[Var, ...] = OUTER_OUTPUTS + (
    Var("iterations", int, "", "quasi-Newton iterations used by the last solve", 0),
    real("grad_norm", 0.0, "", "gradient norm at the returned solution"),
)


class MPCBase(Block):
    """Parameters, weights and step-0 logic shared by the predictive outer loops."""

    feedthrough = True
    inputs = STATE_INPUTS
    outputs = MPC_OUTPUTS
    n_lambda = 1
    #: The prediction model (built by :meth:`build`).
    predictor: LinearPredictor | NonlinearPredictor

    @classmethod
    def mpc_parameters(cls, alpha: float, extra=()) -> tuple[Var, ...]:
        """The parameter declarations of an MPC block with step length ``alpha`` by default."""
        return (
            MODEL_PARAMETERS
            + MPC_WEIGHT_PARAMETERS
            + HORIZON_PARAMETERS
            + (real("alpha", alpha, "", "quasi-Newton step length (report: 0.5 MPC-1, 1 MPC-2)", low=0.0, high=1.0, low_open=True),)
            + SATURATION_PARAMETERS
            + FFGAIN_PARAMETERS
            + tuple(extra)
        )

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        self.h_sub = self.n_ticks * BASE_STEP
        self.horizon = p["horizon"] if p["horizon"] > 0.0 else self.n_lambda * self.h_sub
        if self.horizon < self.n_lambda * self.h_sub - 1e-12:
            raise ParameterError(
                "horizon", f"must be >= n_lambda * h_sub = {self.n_lambda} * {self.h_sub:g} s (eq. 5.12; got {self.horizon:g} s)"
            )
        steps = self.horizon / p["h_pred"]
        if steps > MAX_PREDICTION_STEPS + 1e-9:
            raise ParameterError(
                "h_pred",
                f"horizon / h_pred = {self.horizon:g} s / {p['h_pred']:g} s = {steps:.6g} "
                f"prediction steps, at most {MAX_PREDICTION_STEPS} allowed",
            )
        if abs(steps - round(steps)) > 1e-9 or round(steps) % self.n_lambda:
            raise ParameterError(
                "h_pred",
                f"the horizon {self.horizon:g} s must be a whole number of {self.n_lambda} x h_pred = {self.n_lambda * p['h_pred']:g} s",
            )
        sub_steps = self.h_sub / p["h_pred"]
        if p["delay"] and abs(sub_steps - round(sub_steps)) > 1e-9:
            raise ParameterError(
                "h_pred",
                f"with delay = 1 the period {self.h_sub:g} s must be a whole number of h_pred = {p['h_pred']:g} s (step-0 prediction)",
            )
        self.sub_steps = round(sub_steps)
        self.Q, self.R = self.weights()
        self.P = self.terminal_weight()
        self.ff = p["ffgain"] if p["ffgain"] > 0.0 else design.ffgain(p["eps"], self.h_sub)
        self.lam = [0.0] * self.n_lambda
        self.applied = 0.0
        self.build()
        self.check_budget()

    def check_budget(self) -> None:
        """Raise :class:`ParameterError` when one call could outlast the period (default: the linear MPC rule)."""
        allowed = LINEAR_ITERATIONS_PER_TICK * self.n_ticks
        if self.p["max_iter"] > allowed:
            raise ParameterError(
                "max_iter",
                f"must be <= {allowed} for a {self.h_sub:g} s period ({LINEAR_ITERATIONS_PER_TICK} per 5 ms; got {self.p['max_iter']})",
            )

    def weights(self) -> tuple[np.ndarray, float]:
        """Stage weights ``(Q, R)`` of the design model."""
        return design.weights(self.p)

    def design_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the model the weights refer to."""
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [self.model.g2]])

    def terminal_weight(self) -> np.ndarray:
        """P: the continuous Riccati solution (eq. 3.10) or the explicit ``p11, p12, p22``."""
        p = self.p
        if p["terminal"] == "explicit":
            P = np.array([[p["p11"], p["p12"]], [p["p12"], p["p22"]]])
            eig = np.linalg.eigvalsh(P)
            if eig.min() < -1e-12:
                raise ParameterError("P", f"must be positive semi-definite (eigenvalues {eig.tolist()})")
            return P
        A, B = self.design_model()
        P, _, _ = control.care(A, B, self.Q, [[self.R]])
        return np.asarray(P)

    def build(self) -> None:
        """Prepare the solver (called once at the end of :meth:`setup`)."""

    def states(self, phi: float, phid: float, psi: float, psid: float) -> tuple[float, float]:
        """The internal states of the design model (default: eq. 3.3)."""
        return internal_states(self.model, phi, phid, psi, psid)

    def advance(self, tick: int, u) -> tuple:
        eta1, eta2 = self.states(u[0], u[1], u[2], u[3])
        start = self.predict((eta1, eta2), self.applied) if self.p["delay"] else (eta1, eta2)
        lam, iterations, gnorm = self.solve(start)
        self.lam = lam
        lmax = self.p["lambda_max"]
        applied = min(max(lam[0], -lmax), lmax)
        self.applied = applied
        yref = self.ff * math.asin(applied)
        self.y = (yref, applied, eta1, eta2, iterations, gnorm)
        return self.y

    def predict(self, eta, lam: float) -> tuple[float, float]:
        """The state one period ahead with ``lambda = lam`` held (step 0 with ``delay = 1``)."""
        return self.predictor.predict(eta, lam, self.sub_steps)

    @abstractmethod
    def solve(self, eta0) -> tuple[list[float], int, float]:
        """Optimal lambda pieces from ``eta0``, iterations used and final gradient norm."""


class LinearMPC(MPCBase):
    """Linear MPC on the reduced internal dynamics (3.4) with ``n_lambda`` pieces."""

    predictor: LinearPredictor

    def build(self) -> None:
        A, B = self.design_model()
        self.gradient_structure = self.p.get("gradient", "full")
        self.predictor = LinearPredictor(
            A, B, self.Q, self.P, self.R, self.horizon, self.p["h_pred"], self.n_lambda, self.p["integrator"], self.gradient_structure
        )
        self._H = self.predictor.Hg.tolist()
        self._F = self.predictor.Fg.tolist()

    def solve(self, eta0):
        if self.p["solver"] == "exact":
            lam = self.predictor.exact(eta0).tolist()
            return lam, 0, 0.0
        n = self.n_lambda
        H, F = self._H, self._F
        e1, e2 = eta0
        f = [F[i][0] * e1 + F[i][1] * e2 for i in range(n)]
        p = self.p
        if n == 1:
            h11, f1 = H[0][0], f[0]
            return quasi_newton(
                lambda lam: [h11 * lam[0] + f1],
                lambda lam: lam[0] * (0.5 * h11 * lam[0] + f1),
                self.lam,
                p["alpha"],
                p["max_iter"],
                p["tol"],
            )

        def grad(lam):
            return [sum(H[i][j] * lam[j] for j in range(n)) + f[i] for i in range(n)]

        def cost(lam):
            return sum(lam[i] * (0.5 * sum(H[i][j] * lam[j] for j in range(n)) + f[i]) for i in range(n))

        report = self.gradient_structure == "report"
        return quasi_newton(grad, None if report else cost, self.lam, p["alpha"], p["max_iter"], p["tol"])


class MPC1(LinearMPC):
    """MPC-1: one lambda over the horizon (T = h_sub by default), alpha = 0.5."""

    type_name = "mpc1"
    model_name = "PendubotMPC1"
    description = "Outer loop MPC-1: problem 3.9 with one lambda, quasi-Newton (section 5.4.1)"
    n_lambda = 1
    parameters = MPCBase.mpc_parameters(0.5)


class MPC2(LinearMPC):
    """MPC-2: lambda1 over the first half of the horizon, lambda2 over the second (T = 2 h_sub by default)."""

    type_name = "mpc2"
    model_name = "PendubotMPC2"
    description = "Outer loop MPC-2: problem 3.9 with two lambdas (only lambda1 applied), feed-forward gain eq. 5.16"
    n_lambda = 2
    parameters = MPCBase.mpc_parameters(
        1.0,
        extra=(
            Var(
                "gradient",
                str,
                "",
                "'full' (the gradient of J) or 'report' (the report's per-piece sensitivities: lambda1 sees only Q, sections 6.6-6.7)",
                "full",
                choices=("full", "report"),
            ),
        ),
    )


class NonlinearMPC(MPCBase):
    """Nonlinear MPC of Appendix A.2: states (psi, eta2), dynamics A.10, RK4, two lambdas, Q of A.12.

    The weights of Table 5.6 refer to the linear model; A.12 maps them to
    ``Q_nl = diag(J^2, 1) Q``, and P is the Riccati solution of the linearisation A.11
    with ``Q_nl``. The gradient integrates the forward sensitivities of A.10 with the
    same integrator as the state; iterates are kept in ``|lambda| <= lambda_max``.

    ``solver = "rti"`` (the default) is the real-time Gauss-Newton iteration of
    :mod:`.gauss_newton`: ``newton_steps`` steps per call, the first prepared at the end of
    the previous call (so the state-to-output latency is one pass shorter). It is the
    default because on the benchmark's recorded states two steps land within 1e-9 of the
    optimum (relative cost) in two passes over the horizon, where the report's method
    (``"quasi-newton"``, kept to reproduce Appendix A) takes 16 passes per call on average
    and stops up to 5e-4 above it (docs/benchmarks.md).
    """

    type_name = "nlmpc"
    model_name = "PendubotNLMPC"
    description = "Outer loop nonlinear MPC (Appendix A.2): dynamics A.10, RK4, two lambdas"
    n_lambda = 2
    outputs = MPC_OUTPUTS[:4] + (
        Var("iterations", int, "", "Gauss-Newton steps (solver = 'rti') or quasi-Newton iterations used by the last solve", 0),
        real(
            "grad_norm",
            0.0,
            "",
            "gradient norm (projected on the lambda bounds with 'rti') at the point the last "
            "step started from ('rti') or at the returned solution ('quasi-newton')",
        ),
    )
    parameters = tuple(
        dataclasses.replace(v, default="rk4")
        if v.name == "integrator"
        else dataclasses.replace(
            v,
            description=f"quasi-Newton iteration budget per call (solver = 'quasi-newton'); max_iter * "
            f"horizon / h_pred at most {NLMPC_WORK_PER_SECOND} per second of the period",
        )
        if v.name == "max_iter"
        else Var(
            "solver",
            str,
            "",
            "'rti': real-time Gauss-Newton iteration, the first step prepared before the state "
            "arrives (module gauss_newton); 'quasi-newton': the report's SR1 method (Appendix A, "
            "section 5.4.1)",
            "rti",
            choices=("rti", "quasi-newton"),
        )
        if v.name == "solver"
        else v
        for v in MPCBase.mpc_parameters(
            1.0,
            extra=(
                real(
                    "cos_min",
                    0.05,
                    "",
                    "floor on |cos(psi - yref)| in A.10 (singularity guard)",
                    low=0.0,
                    high=1.0,
                    low_open=True,
                    high_open=True,
                ),
                Var(
                    "newton_steps",
                    int,
                    "",
                    f"Gauss-Newton steps per call with solver = 'rti' (the prepared one included): "
                    f"the iteration budget; newton_steps * (horizon / h_pred + "
                    f"{NEWTON_PASS_OVERHEAD}) at most {NEWTON_WORK_PER_SECOND} per second of "
                    f"the period",
                    2,
                    low=1,
                    high=MAX_ITER,
                ),
            ),
        )
    )
    predictor: NonlinearPredictor

    def check_budget(self) -> None:
        if self.p["solver"] == "rti":
            name, rate, steps = "newton_steps", NEWTON_WORK_PER_SECOND, self.n_steps + NEWTON_PASS_OVERHEAD
            formula = f"newton_steps * (horizon / h_pred + {NEWTON_PASS_OVERHEAD})"
        else:
            name, rate, steps = "max_iter", NLMPC_WORK_PER_SECOND, self.n_steps
            formula = "max_iter * horizon / h_pred"
        work = self.p[name] * steps
        allowed = rate * self.h_sub
        if work > allowed + 1e-9:
            raise ParameterError(
                name,
                f"{formula} = {self.p[name]} * {steps} = {work} must be <= {allowed:g} for a {self.h_sub:g} s period ({rate} per second)",
            )

    def weights(self):
        Q, R = super().weights()
        J = self.model.J
        return np.diag([J * J, 1.0]) @ Q, R

    def design_model(self):
        return np.array([[0.0, 1.0 / self.model.J], [0.0, 0.0]]), np.array([[0.0], [self.model.g2]])

    def build(self) -> None:
        self.n_steps = round(self.horizon / self.p["h_pred"])
        self.pieces = lambda_pieces(self.n_steps, self.n_lambda)
        self.predictor = NonlinearPredictor(
            self.model.J, self.model.g2, self.p["cos_min"], self.Q, self.P, self.R, self.p["h_pred"], self.pieces, self.p["integrator"]
        )
        if self.p["solver"] == "rti":
            self.rti = RealTimeIteration(
                self.predictor, self.p["lambda_max"], self.h_sub / (self.horizon / 2), self.h_sub, self.p["newton_steps"], self.p["tol"]
            )

    def states(self, phi, phid, psi, psid):
        return psi, internal_states(self.model, phi, phid, psi, psid)[1]

    def cost(self, lam, eta0) -> float:
        """Cost of ``lam`` from ``eta0`` (A.10 integrated over the horizon)."""
        return self.predictor.cost(lam, eta0)

    def gradient(self, lam, eta0) -> list[float]:
        """Gradient of :meth:`cost` from the integrated sensitivities."""
        return self.predictor.gradient(lam, eta0)

    def advance(self, tick: int, u) -> tuple:
        y = super().advance(tick, u)
        if self.p["solver"] == "rti":
            self.rti.prepare_next()
        return y

    def solve(self, eta0):
        p = self.p
        if p["solver"] == "rti":
            return self.rti.solve(eta0)
        lmax = p["lambda_max"]

        def project(lam):
            return [min(max(x, -lmax), lmax) for x in lam]

        start = project(self.lam)
        return quasi_newton(
            lambda lam: self.gradient(lam, eta0),
            lambda lam: self.cost(lam, eta0),
            start,
            p["alpha"],
            p["max_iter"],
            p["tol"],
            project,
            max_step=2.0 * lmax,
        )
