"""Input checks shared by the filter, the steady state and the consistency tests.

Each check returns the validated array (as float, symmetrised where that is the contract) or
raises TypeError/ValueError with a message that names the argument and the expected shape.
"""

from __future__ import annotations

import numpy as np

from imulib.models import StateSpaceModel

METHODS = ("auto", "recursive", "steady-state")


def check_model(model: StateSpaceModel) -> StateSpaceModel:
    if not isinstance(model, StateSpaceModel):
        raise TypeError(
            "model must be an imulib.models.StateSpaceModel (use models.constant_velocity or "
            f"models.constant_acceleration), got {type(model).__name__}"
        )
    return model


def check_x0(model: StateSpaceModel, x0: np.ndarray, runs: int | None = None) -> np.ndarray:
    x0 = np.asarray(x0, dtype=float)
    n = model.n
    allowed = [(n,)] if runs is None else [(n,), (runs, n)]
    if x0.shape not in allowed:
        shapes = " or ".join(str(s) for s in allowed)
        raise ValueError(f"x0 must have shape {shapes} for this model, got {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0 must be finite")
    return x0


def check_P0(model: StateSpaceModel, P0: np.ndarray) -> np.ndarray:
    P0 = np.asarray(P0, dtype=float)
    n = model.n
    if P0.shape != (n, n):
        raise ValueError(f"P0 must have shape ({n}, {n}) for this model, got {P0.shape}")
    if not np.all(np.isfinite(P0)):
        raise ValueError("P0 must be finite")
    scale = max(float(np.max(np.abs(P0))), np.finfo(float).tiny)
    if np.max(np.abs(P0 - P0.T)) > 1e-12 * scale:
        raise ValueError("P0 must be symmetric")
    P0 = 0.5 * (P0 + P0.T)
    if np.linalg.eigvalsh(P0).min() < -1e-12 * scale:
        raise ValueError("P0 must be positive semi-definite (it has a negative eigenvalue)")
    return P0


def check_z(
    model: StateSpaceModel, z: np.ndarray, *, batch: bool = False
) -> tuple[np.ndarray, np.ndarray | None]:
    z = np.asarray(z, dtype=float)
    m = model.m
    names = ", ".join(model.measurement_names)
    if batch:
        if z.ndim == 2 and m == 1:
            z = z[:, :, None]
        if z.ndim != 3 or z.shape[2] != m:
            raise ValueError(
                f"Z must have shape (runs, N, {m}) for this model (measuring {names}), "
                f"got {z.shape}"
            )
        if z.shape[0] < 1 or z.shape[1] < 1:
            raise ValueError("Z must hold at least one run of at least one step")
    else:
        if z.ndim == 1 and m == 1:
            z = z[:, None]
        if z.ndim == 1:
            raise ValueError(
                f"z must have shape (N, {m}) for this model (measuring {names}); a 1-D z is "
                "allowed only for a single measured component"
            )
        if z.ndim != 2 or z.shape[1] != m:
            raise ValueError(
                f"z must have shape (N, {m}) for this model (measuring {names}), got {z.shape}"
            )
        if z.shape[0] < 1:
            raise ValueError("z must hold at least one measurement")
    if np.isfinite(z).all():
        return z, None
    if np.isinf(z).any():
        raise ValueError("z must not contain ±inf (use NaN to mark a missing measurement)")
    # A component counts as measured only if it is finite in every run.
    finite = np.isfinite(z).all(axis=0) if batch else np.isfinite(z)
    return z, finite


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return method


def check_alpha(alpha: float) -> float:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    return float(alpha)
