"""Least-squares estimate of the outer loop's feedback gains, eq. 6.2 (report section 6.6).

Assuming the outer loop acts like a static linear law ``yref = -K [eta1, eta2]^T`` (eq. 6.1),
the recorded ``yref`` and internal states over ``N`` samples give::

    K_hat = -yref X^T (X X^T)^-1,    X = [eta1; eta2]  (2 x N)

which is the ordinary least-squares solution of ``X^T K^T = -yref^T``; it is computed
with :func:`numpy.linalg.lstsq` (the normal equations of eq. 6.2 square the condition
number). The internal states are those of eq. 3.3, ``eta1 = J sin(psi - phi)``,
``eta2 = J psid cos(psi - phi) + J2 phid``, so ``K_hat`` is in the units of the designed
gains (Table 5.4, Table 5.6 ``K = R^-1 B^T P``) and compares with them directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.results import read_result
from pendubot_fmu.model import PendubotParameters, internal_states

STATE_NAMES = ("phi", "phid", "psi", "psid")
#: Nodes searched, in this order, for the four state columns when none is named.
STATE_NODE_PREFERENCE = ("filter", "plant")


class GainLogError(ValueError):
    """A log lacks the columns the estimate needs (the message names the file and the columns)."""


@dataclass(frozen=True)
class GainEstimate:
    """Result of :func:`estimate_gains`.

    Attributes
    ----------
    K : numpy.ndarray, shape (2,)
        ``[K1, K2]`` of ``yref = -K [eta1, eta2]^T`` (1/(kg m^2), s/(kg m^2)).
    residual_rms : float
        RMS of ``yref + K_hat X`` (rad).
    relative_residual : float
        ``||yref + K_hat X|| / ||yref||`` (0: the law is exactly linear).
    n : int
        Number of samples used.
    """

    K: np.ndarray
    residual_rms: float
    relative_residual: float
    n: int


def estimate_gains(yref, eta1, eta2) -> GainEstimate:
    """Least-squares gains of eq. 6.2.

    Parameters
    ----------
    yref : array_like, shape (N,)
        Outer-loop output (rad).
    eta1 : array_like, shape (N,)
        First internal state (kg m^2).
    eta2 : array_like, shape (N,)
        Second internal state (kg m^2/s).

    Returns
    -------
    GainEstimate

    Raises
    ------
    ValueError
        On arrays of different lengths, non-finite values, fewer than 2 samples or
        regressors without two independent directions (rank < 2).
    """
    y = np.asarray(yref, dtype=float).ravel()
    X = np.column_stack([np.asarray(eta1, dtype=float).ravel(), np.asarray(eta2, dtype=float).ravel()])
    if X.shape[0] != y.shape[0]:
        raise ValueError(f"yref has {y.shape[0]} samples, the states {X.shape[0]}")
    if y.shape[0] < 2:
        raise ValueError(f"need at least 2 samples, got {y.shape[0]}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise ValueError("yref and the states must be finite")
    coef, _, rank, _ = np.linalg.lstsq(X, -y, rcond=None)
    if rank < 2:
        raise ValueError("the internal states do not excite two independent directions (rank < 2)")
    residual = y + X @ coef
    norm_y = float(np.linalg.norm(y))
    return GainEstimate(
        coef, float(math.sqrt(np.mean(residual**2))), float(np.linalg.norm(residual) / norm_y) if norm_y > 0 else math.inf, int(y.shape[0])
    )


def _find_column(columns, suffix: str, path: Path) -> str:
    found = [c for c in columns if c.endswith("." + suffix)]
    if not found:
        raise GainLogError(f"{path}: no column '*.{suffix}' (columns: {', '.join(columns)})")
    return found[0]


def state_node(columns, path: Path, node: str | None = None) -> str:
    """The node whose ``phi, phid, psi, psid`` columns give the states.

    Parameters
    ----------
    columns : sequence of str
        Column names of the log.
    path : Path
        The log (for messages).
    node : str, optional
        Use this node; by default the first of :data:`STATE_NODE_PREFERENCE` with all four
        columns, else the first node that has them.
    """
    nodes = sorted({c.split(".", 1)[0] for c in columns if "." in c})
    complete = [n for n in nodes if all(f"{n}.{s}" in columns for s in STATE_NAMES)]
    if node is not None:
        if node not in complete:
            raise GainLogError(f"{path}: node '{node}' lacks some of the columns {', '.join(f'{node}.{s}' for s in STATE_NAMES)}")
        return node
    for preferred in STATE_NODE_PREFERENCE:
        if preferred in complete:
            return preferred
    if not complete:
        raise GainLogError(f"{path}: no node with all four columns phi, phid, psi, psid")
    return complete[0]


def estimate_from_columns(
    data: dict, path: Path | str = "<data>", node: str | None = None, start: float = 0.0, params: PendubotParameters | None = None
) -> tuple[GainEstimate, str, str]:
    """Eq. 6.2 on a result CSV or HIL log read by :func:`cosim.results.read_result`.

    Parameters
    ----------
    data : dict of numpy.ndarray
        Columns by name (``time``, ``<node>.<variable>``).
    path : Path or str
        Where the data came from (for messages).
    node : str, optional
        The node that provides the states (see :func:`state_node`).
    start : float
        Use the rows with ``time >= start`` (s).
    params : PendubotParameters, optional
        Model constants of eq. 3.3 (default: Table 2.1).

    Returns
    -------
    (estimate, yref_column, state_node)
    """
    path = Path(path)
    columns = list(data)
    yref_col = _find_column(columns, "yref", path)
    node = state_node(columns, path, node)
    p = params or PendubotParameters()
    keep = data["time"] >= start if "time" in data else np.ones(len(data[yref_col]), dtype=bool)
    phi, phid, psi, psid = (data[f"{node}.{s}"][keep] for s in STATE_NAMES)
    eta = np.array([internal_states(p, *x) for x in zip(phi.tolist(), phid.tolist(), psi.tolist(), psid.tolist())])
    if eta.size == 0:
        raise GainLogError(f"{path}: no rows with time >= {start:g} s")
    return estimate_gains(data[yref_col][keep], eta[:, 0], eta[:, 1]), yref_col, node


def estimate_from_log(path: Path | str, node: str | None = None, start: float = 0.0) -> tuple[GainEstimate, str, str]:
    """:func:`estimate_from_columns` on the CSV at ``path`` (simulation result or HIL log)."""
    path = Path(path)
    data = read_result(path, GainLogError)
    return estimate_from_columns(data, path, node, start)
