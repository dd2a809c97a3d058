"""The exact constant-gain engine behind :func:`imulib.kalman.run`'s fast path (private).

Once the gain has converged, the filter is the constant-coefficient linear recursion
``x[k] = A x[k-1] + K z[k]`` with ``A = (I − K H) F``, and its covariance obeys
``P[k] = A P[k-1] Aᵀ + C``. Both are evaluated here in compiled code, exactly up to rounding:
the states are ordered by the strongly connected components of A's sparsity graph (a
block-triangular permutation; for the thesis's models, which measure the highest derivative
only, every component is a single state), each component is run as a first-order recursion
with :func:`scipy.signal.lfilter` (a cumulative sum for the integrators whose pole is exactly
1), and larger components (position measured) are triangularised by a complex Schur
decomposition. No eigen-decomposition is needed, so the Wiener model's chain of integrators (a
repeated eigenvalue 1, not diagonalisable) is handled exactly.

Nothing here is public: :mod:`imulib.kalman.filter` is the only caller, and the tests reach it
through ``run(..., method="steady-state")`` against ``method="recursive"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
import scipy.signal
import scipy.sparse
import scipy.sparse.csgraph

from imulib.models import StateSpaceModel


def _topological_components(A: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of A's dependency graph, dependencies first."""
    d = A.shape[0]
    # Edge j -> i when state i depends on state j (A[i, j] != 0).
    graph = scipy.sparse.csr_array((A != 0).T.astype(np.int8))
    ncomp, labels = scipy.sparse.csgraph.connected_components(
        graph, directed=True, connection="strong"
    )
    members = [np.flatnonzero(labels == c) for c in range(ncomp)]
    depends = [set() for _ in range(ncomp)]
    for i in range(d):
        for j in np.flatnonzero(A[i]):
            if labels[i] != labels[j]:
                depends[labels[i]].add(labels[j])
    order: list[int] = []
    done: set[int] = set()
    pending = list(range(ncomp))
    while pending:
        ready = [c for c in pending if depends[c] <= done]
        for c in ready:
            order.append(c)
            done.add(c)
        pending = [c for c in pending if c not in done]
    return [members[c] for c in order]


def _first_order(pole: complex | float, drive: np.ndarray, start: np.ndarray, out: np.ndarray):
    """out[:, k] = pole * out[:, k-1] + drive[:, k], out[:, -1] = start (``drive`` is consumed)."""
    if pole == 1.0:
        # A pure integrator: the same additions as the recursion, in the same order.
        drive[:, 0] += start
        np.cumsum(drive, axis=-1, out=out)
    elif pole == 0.0:
        out[...] = drive
    else:
        zi = (pole * start)[:, None]
        out[...] = scipy.signal.lfilter([1.0], [1.0, -pole], drive, axis=-1, zi=zi)[0]


def _add_delayed(term: np.ndarray, gain: complex | float, y: np.ndarray, start: np.ndarray):
    """term[:, k] += gain * y[:, k-1] for every k, with y[:, -1] = start."""
    term[:, 0] += gain * start
    if term.shape[1] > 1:
        term[:, 1:] += gain * y[:, :-1]


def combine(weights: np.ndarray, inputs: np.ndarray) -> np.ndarray | None:
    """Σ_j weights[j] inputs[:, j] over the non-zero weights only; None if all are zero.

    The gains and measurement matrices here are sparse (one axis never feeds another), and
    the arrays are long: skipping the zeros beats a dense matrix product, which is memory bound.
    """
    nonzero = np.flatnonzero(weights)
    if not nonzero.size:
        return None
    out = weights[nonzero[0]] * inputs[:, nonzero[0]]
    for j in nonzero[1:]:
        out += weights[j] * inputs[:, j]
    return out


def linear_recursion(
    A: np.ndarray,
    start: np.ndarray,
    out: np.ndarray,
    gain: np.ndarray | None = None,
    inputs: np.ndarray | None = None,
    constant: np.ndarray | None = None,
    wanted: np.ndarray | None = None,
) -> np.ndarray:
    """Evaluate y[k] = A y[k-1] + gain u[k] + constant for every k, with y[-1] = start.

    ``start`` has shape (B, d) (B independent sequences); ``out`` has shape (B, d, steps) and
    receives y; ``inputs`` (u) has shape (B, p, steps) and ``gain`` shape (d, p), or both are
    None; ``constant`` has shape (d,) or is None. States that are not among ``wanted`` (nor
    needed by them) are left untouched. Returns a boolean mask of the states that were written
    (the others are identically zero or not wanted).

    Exact up to rounding: a block-triangular permutation (the strongly connected components of
    A's sparsity graph), a complex Schur form inside each component with more than one state,
    and first-order recursions, by lfilter or by a cumulative sum where the pole is exactly 1.
    When only the highest derivative is measured (the thesis's models) every component is a
    single state; measuring position couples each axis into one component.
    """
    d = A.shape[0]
    B, _, steps = out.shape
    components = _topological_components(A)
    if wanted is not None:
        closure = np.zeros(d, dtype=bool)
        closure[wanted] = True
        depends = A != 0
        while True:
            grown = closure | depends[closure].any(axis=0)
            if np.array_equal(grown, closure):
                break
            closure = grown
        components = [c for c in components if closure[c].all()]
    written = np.zeros(d, dtype=bool)

    for comp in components:
        members = set(comp.tolist())
        drives = []
        nonzero = False
        for i in comp:
            term = None if gain is None else combine(gain[i], inputs)
            touched = term is not None
            if term is None:
                term = np.zeros((B, steps))
            if constant is not None and constant[i] != 0.0:
                term += constant[i]
                touched = True
            for j in np.flatnonzero(A[i]):
                if j not in members and written[j]:
                    _add_delayed(term, A[i, j], out[:, j], start[:, j])
                    touched = True
                elif j not in members and np.any(start[:, j]):
                    # A state that is zero throughout except for its start value.
                    term[:, 0] += A[i, j] * start[:, j]
                    touched = True
            drives.append(term)
            nonzero = nonzero or touched or bool(np.any(start[:, i]))
        if not nonzero:
            continue
        if len(comp) == 1:
            i = comp[0]
            _first_order(A[i, i], drives[0], start[:, i], out[:, i])
            written[i] = True
            continue
        T, Z = scipy.linalg.schur(A[np.ix_(comp, comp)], output="complex")
        Zh = Z.conj().T
        v = np.einsum("ab,rbk->rak", Zh, np.stack(drives, axis=1))
        w0 = start[:, comp] @ Zh.T
        w = np.empty_like(v)
        for r in range(len(comp) - 1, -1, -1):
            term = v[:, r].copy()
            for c in range(r + 1, len(comp)):
                if T[r, c] != 0.0:
                    _add_delayed(term, T[r, c], w[:, c], w0[:, c])
            _first_order(T[r, r], term, w0[:, r], w[:, r])
        out[:, comp] = np.einsum("ab,rbk->rak", Z, w).real
        written[comp] = True
    return written


def _sym_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n)


def _lyapunov_matrix(A: np.ndarray) -> np.ndarray:
    """Matrix M with vech(A P Aᵀ) = M vech(P) for symmetric P (vech = upper triangle)."""
    n = A.shape[0]
    iu, ju = _sym_index(n)
    d = len(iu)
    pos = np.full((n, n), -1)
    pos[iu, ju] = np.arange(d)
    pos[ju, iu] = np.arange(d)
    M = np.zeros((d, d))
    for a in range(d):
        i, j = iu[a], ju[a]
        outer = np.outer(A[i], A[j])
        np.add.at(M[a], pos.ravel(), outer.ravel())
    return M


@dataclass(frozen=True, eq=False)
class Covariance:
    """Covariance, gain and innovation covariance for every step, stored compactly.

    ``head`` arrays hold the time-varying steps 0..h-1; steps h..N-1 use the constant gain and
    innovation covariance, and P follows P[k] = A P[k-1] Aᵀ + C from P[h-1].
    """

    N: int
    P_head: np.ndarray
    K_head: np.ndarray
    S_head: np.ndarray
    K_tail: np.ndarray | None = None
    S_tail: np.ndarray | None = None
    A_tail: np.ndarray | None = None
    C_tail: np.ndarray | None = None

    def __post_init__(self):
        for array in (self.P_head, self.K_head, self.S_head, self.K_tail, self.S_tail):
            if array is not None:
                array.setflags(write=False)

    @property
    def h(self) -> int:
        return self.P_head.shape[0]

    def _tail_entries(self, wanted: np.ndarray | None) -> np.ndarray:
        """Upper-triangle entries of P for the steps h..N-1, shape (n(n+1)/2, N-h)."""
        n = self.P_head.shape[1]
        iu, ju = _sym_index(n)
        start = self.P_head[-1][iu, ju][None, :]
        out = np.zeros((1, len(iu), self.N - self.h))
        M = _lyapunov_matrix(self.A_tail)
        linear_recursion(M, start, out, constant=self.C_tail[iu, ju], wanted=wanted)
        return out[0]

    @cached_property
    def P(self) -> np.ndarray:
        if self.h == self.N:
            return self.P_head
        n = self.P_head.shape[1]
        iu, ju = _sym_index(n)
        entries = self._tail_entries(None)
        P = np.empty((self.N, n, n))
        P[: self.h] = self.P_head
        for a, (i, j) in enumerate(zip(iu, ju, strict=True)):
            P[self.h :, i, j] = entries[a]
            P[self.h :, j, i] = entries[a]
        P.setflags(write=False)
        return P

    @cached_property
    def P_diagonal(self) -> np.ndarray:
        head = np.diagonal(self.P_head, axis1=1, axis2=2)
        if self.h == self.N:
            return head
        if "P" in self.__dict__:
            return np.diagonal(self.P, axis1=1, axis2=2)
        n = self.P_head.shape[1]
        iu, ju = _sym_index(n)
        diag_pos = np.flatnonzero(iu == ju)
        entries = self._tail_entries(diag_pos)
        out = np.empty((self.N, n))
        out[: self.h] = head
        for i, a in enumerate(diag_pos):
            out[self.h :, i] = entries[a]
        return out

    def _expand(self, head: np.ndarray, tail: np.ndarray | None) -> np.ndarray:
        if self.h == self.N:
            return head
        out = np.empty((self.N, *head.shape[1:]))
        out[: self.h] = head
        out[self.h :] = tail
        out.setflags(write=False)
        return out

    @cached_property
    def K(self) -> np.ndarray:
        return self._expand(self.K_head, self.K_tail)

    @cached_property
    def S(self) -> np.ndarray:
        return self._expand(self.S_head, self.S_tail)

    @cached_property
    def K_norm(self) -> np.ndarray:
        head = np.linalg.norm(self.K_head, ord=2, axis=(1, 2))
        if self.h == self.N:
            return head
        tail = np.linalg.norm(self.K_tail, ord=2)
        return np.concatenate([head, np.full(self.N - self.h, tail)])

    @cached_property
    def P_norm(self) -> np.ndarray:
        # P is symmetric positive semi-definite, so its 2-norm is its largest eigenvalue.
        return np.linalg.eigvalsh(self.P)[:, -1]


def constant_gain_tail(
    model: StateSpaceModel,
    K: np.ndarray,
    xT: np.ndarray,
    nuT: np.ndarray,
    nis_values: np.ndarray,
    zT: np.ndarray,
    h: int,
    S: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Fill steps h..N-1 of the estimates, innovations and NIS with the constant gain K.

    ``xT`` (B, n, N), ``nuT`` (B, m, N) and ``nis_values`` (B, N) hold the recursive steps
    0..h-1 and are written in place from step h on; ``zT`` is (B, m, N), ``S`` the constant
    innovation covariance. Returns (A, C), the transition and driving term of the covariance
    recursion P[k] = A P[k-1] Aᵀ + C that :class:`Covariance` evaluates on first access.
    """
    F, Q, H, R = (np.asarray(a) for a in (model.F, model.Q, model.H, model.R))
    m = model.m
    IKH = np.eye(model.n) - K @ H
    A = IKH @ F
    C = IKH @ Q @ IKH.T + K @ R @ K.T
    z_tail = np.ascontiguousarray(zT[:, :, h:])  # every component's sequence contiguous
    tail = xT[:, :, h:]
    written = linear_recursion(A, xT[:, :, h - 1], tail, gain=K, inputs=z_tail)
    tail[:, ~written] = 0.0
    # ν[k] = z[k] - H F x[k-1], and NIS = |L⁻¹ ν|² with S = L Lᵀ.
    x_previous = xT[:, :, h - 1 : -1]
    HF = H @ F
    nu = nuT[:, :, h:]
    for i in range(m):
        predicted = combine(HF[i], x_previous)
        if predicted is None:
            nu[:, i] = z_tail[:, i]
        else:
            np.subtract(z_tail[:, i], predicted, out=nu[:, i])
    L_inv = scipy.linalg.solve_triangular(np.linalg.cholesky(S), np.eye(m), lower=True)
    nis_tail = nis_values[:, h:]
    nis_tail[...] = 0.0
    for i in range(m):
        w = combine(L_inv[i], nu)
        w *= w
        nis_tail += w
    return A, 0.5 * (C + C.T)
