"""The exact constant-gain engine behind :func:`imulib.kalman.run`'s fast path (private).

Once the gain has converged, the filter is the constant-coefficient linear recursion
``x[k] = A x[k-1] + K z[k]`` with ``A = (I − K H) F``, and its covariance obeys
``P[k] = A P[k-1] Aᵀ + C``. Both are evaluated here exactly up to rounding: the states are
ordered by the strongly connected components of A's sparsity graph (a block-triangular
permutation; for the thesis's models, which measure the highest derivative only, every
component is a single state), each component is run as a first-order recursion, and larger
components (position measured) are triangularised by a complex Schur decomposition. No
eigen-decomposition is needed, so the Wiener model's chain of integrators (a repeated
eigenvalue 1, not diagonalisable) is handled exactly.

Speed (issue 27). Where every component is a single state (the thesis's models, which measure
the highest derivative only), the whole tail is one compiled pass per axis
(:func:`_group_steps`, numba): each step's states, innovations and NIS from the previous step,
every output written once, the axes on two threads (the loops release the GIL). Elsewhere (a
component of several states: position measured) the record is walked in blocks of ``BLOCK``
steps, so that every intermediate array stays in the cache; each first-order recursion runs as
rows of ``ROW`` steps evaluated by one matrix product and chained by pole^ROW
(:func:`_first_order`), instead of one dependent multiply-add per step. The results depend
neither on the block length nor on the engine beyond a few ε (tests/test_kalman.py).

Nothing here is public: :mod:`imulib.kalman.filter` is the only caller, and the tests reach it
through ``run(..., method="steady-state")`` against ``method="recursive"``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from imulib.models import StateSpaceModel
from imulib.threads import share


def _topological_components(A: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of A's dependency graph, dependencies first.

    State i depends on state j where A[i, j] ≠ 0. From the transitive closure R (R[i, j]:
    i depends on j through any chain, or i = j; squared until it stops growing, log₂ n
    products of an n × n boolean matrix), i and j share a component where R[i, j] and R[j, i];
    a component that depends on another depends on strictly more states, so sorting the
    components by that number puts every one after those it depends on.
    """
    d = A.shape[0]
    reach = (A != 0) | np.eye(d, dtype=bool)
    while True:
        grown = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(grown, reach):
            break
        reach = grown
    same = reach & reach.T
    components, seen = [], np.zeros(d, dtype=bool)
    for i in range(d):
        if not seen[i]:
            members = np.flatnonzero(same[i])
            seen[members] = True
            components.append(members)
    return sorted(components, key=lambda c: int(reach[c[0]].sum()))


#: Steps evaluated at a time: a block's intermediate arrays (512 kB each) stay in the cache,
#: and the Python work per block is small against its arithmetic. Measured on the thesis's
#: models at 882,472 steps: 8192 and 16384 lose to the per-block overhead, 2**18 and more to
#: memory traffic; 65536 was fastest.
BLOCK = 65536

#: Steps per row of the blocked first-order recursion (:func:`_first_order`).
ROW = 16
#: Rows per matrix product: below OpenBLAS's threshold for threading (m·n·k < 2**18 for a
#: product, m·n < 9216 for a matrix-vector one), whose thread wake-ups cost more than these
#: small products, many times more on a loaded machine.
_GEMM_ROWS = 512


#: Whether :func:`constant_gain_tail` runs its compiled loops (:func:`_group_steps`)
#: where A's components are single states; False: the blocked NumPy engine (the tests compare).
COMPILED = True
#: Threads for the compiled loops' independent groups (the axes; each loop releases the GIL).
THREADS = 2


@functools.lru_cache(maxsize=64)
def _row_response(pole: complex | float) -> tuple[np.ndarray, np.ndarray, complex | float]:
    """For y[k] = pole y[k-1] + u[k] over one row of ROW steps from a zero start: the matrix
    W with y = u W (W[j, i] = pole^(i-j) for j ≤ i), its last column (the row's end value),
    and pole^ROW."""
    i = np.arange(ROW)
    lag = i[None, :] - i[:, None]
    W = np.where(lag >= 0, np.asarray(pole) ** np.maximum(lag, 0), 0.0)
    end = np.ascontiguousarray(W[:, -1])
    for array in (W, end):
        array.setflags(write=False)
    return W, end, pole**ROW


def _first_order_serial(pole, drive: np.ndarray, start: np.ndarray, out: np.ndarray):
    """The recursion step by step: a cumulative sum (pole 1) or lfilter."""
    if pole == 1.0:
        drive[:, 0] += start
        np.cumsum(drive, axis=-1, out=out)
    else:
        import scipy.signal  # lazy: see _topological_components

        zi = (pole * start)[:, None]
        out[...] = scipy.signal.lfilter([1.0], [1.0, -pole], drive, axis=-1, zi=zi)[0]


def _first_order_serial_any(pole, drive: np.ndarray, start: np.ndarray, out: np.ndarray):
    """out[:, k] = pole * out[:, k-1] + drive[:, k] step by step (any pole)."""
    if pole == 0.0:
        out[...] = drive
    else:
        _first_order_serial(pole, drive, start, out)


def _first_order(pole: complex | float, drive: np.ndarray, start: np.ndarray, out: np.ndarray):
    """out[:, k] = pole * out[:, k-1] + drive[:, k], out[:, -1] = start (``drive`` is consumed).

    Step by step, a recursion runs at one dependent multiply-add per step, far below what the
    core can do (numpy's cumulative sum and lfilter both do). So the steps are cut into rows
    of ``ROW``, and with u the drive of one row and W its zero-start response matrix
    (:func:`_row_response`):

    1. each row's end value from a zero start, u · W[:, -1] (a matrix-vector product);
    2. the rows' true end values, chained serially with pole^ROW (ROW times fewer steps);
    3. the previous row's end value enters as pole · y_end[r-1] added to the row's first drive;
    4. every row at once, y = u W (matrix products of ``_GEMM_ROWS`` rows, BLAS).

    This is the same sum, Σ pole^(k-j) u[j], grouped differently: for |pole| ≤ 1 no partial
    sum exceeds the terms' own sizes, so the result differs from the step-by-step recursion by
    a few ε of its magnitude (tests/test_kalman.py). Poles outside the unit circle (not a
    steady-state filter's) and short stretches take the step-by-step recursion.
    """
    if pole == 0.0:
        out[...] = drive
        return
    B, steps = drive.shape
    rows = steps // ROW
    if abs(pole) > 1.0 or rows < 2:
        _first_order_serial(pole, drive, start, out)
        return
    W, end, pole_row = _row_response(pole)
    main = rows * ROW
    u = drive[:, :main].reshape(B, rows, ROW)
    dtype = np.result_type(drive, W)
    pieces = [slice(r, min(r + _GEMM_ROWS, rows)) for r in range(0, rows, _GEMM_ROWS)]
    row_ends = np.empty((B, rows), dtype=dtype)
    for piece in pieces:
        np.matmul(u[:, piece], end, out=row_ends[:, piece])
    ends = np.empty((B, rows), dtype=dtype)
    _first_order_serial(pole_row, row_ends, start, ends)
    u[:, 0, 0] += pole * start
    u[:, 1:, 0] += pole * ends[:, :-1]
    in_place = out.strides[-1] == out.itemsize and out.dtype == dtype
    # Splitting the contiguous step axis into rows gives a view of out.
    y = out[:, :main].reshape(B, rows, ROW) if in_place else np.empty((B, rows, ROW), dtype)
    for piece in pieces:
        np.matmul(u[:, piece], W, out=y[:, piece])
    if not in_place:
        out[:, :main] = y.reshape(B, main)
    if main < steps:
        _first_order_serial(pole, drive[:, main:], ends[:, -1], out[:, main:])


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


class LinearRecursion:
    """y[k] = A y[k-1] + gain u[k] + constant, evaluated block after block of steps.

    The plan (components of A in dependency order, their Schur forms, the states that the
    ``wanted`` ones need) is made once; :meth:`block` then evaluates any stretch of steps from
    the state before it, so that a long record is processed in cache-sized blocks (``BLOCK``)
    with the same arithmetic as in one piece: the first-order recursions carry their state
    from one block to the next exactly (lfilter's initial condition, the cumulative sum's
    start), so the result does not depend on the block length.

    Exact up to rounding: a block-triangular permutation (the strongly connected components of
    A's sparsity graph), a complex Schur form inside each component with more than one state,
    and first-order recursions, by lfilter or by a cumulative sum where the pole is exactly 1.
    When only the highest derivative is measured (the thesis's models) every component is a
    single state; measuring position couples each axis into one component.
    """

    def __init__(
        self, A: np.ndarray, gain: np.ndarray | None = None, wanted=None, *, rows: bool = True
    ):
        d = A.shape[0]
        self.A, self.gain = A, gain
        self.first_order = _first_order if rows else _first_order_serial_any
        components = _topological_components(A)
        closure = np.zeros(d, dtype=bool)
        if wanted is None:
            closure[:] = True
        else:
            closure[wanted] = True
            depends = A != 0
            while True:
                grown = closure | depends[closure].any(axis=0)
                if np.array_equal(grown, closure):
                    break
                closure = grown
            components = [c for c in components if closure[c].all()]
        #: The states evaluated (the wanted ones and those they depend on); every other state
        #: of ``out`` is left untouched.
        self.closure = closure
        self.components = []
        for comp in components:
            members = set(comp.tolist())
            outside = [
                [(int(j), A[i, j]) for j in np.flatnonzero(A[i]) if j not in members] for i in comp
            ]
            schur = None
            if len(comp) > 1:
                import scipy.linalg  # lazy: only a component of several states needs SciPy

                T, Z = scipy.linalg.schur(A[np.ix_(comp, comp)], output="complex")
                schur = (T, Z, Z.conj().T)
            self.components.append((comp, outside, schur))

    def block(self, start, out, inputs=None, constant=None) -> None:
        """Evaluate ``out`` (B, d, steps) from ``start`` (B, d), the state before its first step.

        ``inputs`` (u) has shape (B, p, steps) (None without a gain); ``constant`` has shape
        (d,) or is None. States of the closure that nothing drives are set to zero.
        """
        B, _, steps = out.shape
        written = np.zeros(self.A.shape[0], dtype=bool)
        for comp, outside, schur in self.components:
            drives = []
            nonzero = False
            for i, deps in zip(comp, outside, strict=True):
                term = None if self.gain is None else combine(self.gain[i], inputs)
                touched = term is not None
                if term is None:
                    term = np.zeros((B, steps))
                if constant is not None and constant[i] != 0.0:
                    term += constant[i]
                    touched = True
                for j, a in deps:
                    if written[j]:
                        _add_delayed(term, a, out[:, j], start[:, j])
                        touched = True
                    elif np.any(start[:, j]):
                        # A state that is zero throughout except for its start value.
                        term[:, 0] += a * start[:, j]
                        touched = True
                drives.append(term)
                nonzero = nonzero or touched or bool(np.any(start[:, i]))
            if not nonzero:
                out[:, comp] = 0.0
                continue
            written[comp] = True
            if schur is None:
                i = comp[0]
                self.first_order(self.A[i, i], drives[0], start[:, i], out[:, i])
                continue
            T, Z, Zh = schur
            v = np.einsum("ab,rbk->rak", Zh, np.stack(drives, axis=1))
            w0 = start[:, comp] @ Zh.T
            w = np.empty_like(v)
            for r in range(len(comp) - 1, -1, -1):
                term = v[:, r].copy()
                for c in range(r + 1, len(comp)):
                    if T[r, c] != 0.0:
                        _add_delayed(term, T[r, c], w[:, c], w0[:, c])
                self.first_order(T[r, r], term, w0[:, r], w[:, r])
            out[:, comp] = np.einsum("ab,rbk->rak", Z, w).real


def blocks(steps: int, block: int = BLOCK):
    """The slices of ``range(steps)`` in blocks of ``block`` steps."""
    return [slice(lo, min(lo + block, steps)) for lo in range(0, steps, block)]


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
    needed by them) are left untouched. Returns a boolean mask of the states that were written.
    See :class:`LinearRecursion`; evaluated here in blocks of ``BLOCK`` steps, step by step
    (the covariance, the one caller, keeps the numbers of the plain recursion to the bit).
    """
    plan = LinearRecursion(A, gain, wanted, rows=False)
    for part in blocks(out.shape[2]):
        plan.block(start, out[:, :, part], None if inputs is None else inputs[:, :, part], constant)
        start = out[:, :, part.stop - 1]
    return plan.closure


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


def _groups(A: np.ndarray, K: np.ndarray, HF: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The independent parts of the constant-gain filter: (states, measurements) of each.

    States and measurement components are joined where A, K or H F couples them (weakly
    connected components): for the thesis's models every axis is one group, so the axes can
    run side by side. Both index lists are sorted, so that every sum over a group's entries
    runs in the order of the full matrices.
    """
    n, m = K.shape
    parent = list(range(n + m))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    edges = [(i, j) for i, j in zip(*np.nonzero(A), strict=True)]
    edges += [(i, n + j) for i, j in zip(*np.nonzero(K), strict=True)]
    edges += [(n + j, i) for j, i in zip(*np.nonzero(HF), strict=True)]
    for a, c in edges:
        parent[root(a)] = root(c)
    labels = np.array([root(a) for a in range(n + m)])
    out = []
    for label in dict.fromkeys(labels.tolist()):
        members = np.flatnonzero(labels == label)
        out.append((members[members < n], members[members >= n] - n))
    return out


def _as_tuples(M: np.ndarray) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in M)


def _group_steps(states, measured, A, K, HF, z, x, nu, h, b):
    """One group of run b (:func:`_groups`), steps h..N-1, in one pass: x and ν.

    The plain-Python source of the loop that :func:`_compiled` compiles (numba, nogil). Every
    step computes, for each state i of the group,

        x_i[k] = A_ii x_i[k-1] + (Σ_j K_ij z_j[k] + Σ_(j≠i) A_ij x_j[k-1]),

    and ν_j[k] = z_j[k] − Σ_i (H F)_ji x_i[k-1]: the terms of the NumPy engine
    (:meth:`LinearRecursion.block` with step-by-step first-order recursions, and
    :func:`constant_gain_tail`'s ν) in its order. The small matrices come as tuples, so that
    numba compiles one loop per group size with every inner loop unrolled; their zero entries
    add exact zeros. Only the previous step is read back; each output is written once.
    """
    g, q = len(states), len(measured)
    for k in range(h, x.shape[2]):
        for i in range(g):
            term = 0.0
            for j in range(q):
                term += K[i][j] * z[b, measured[j], k]
            for j in range(g):
                if j != i:
                    term += A[i][j] * x[b, states[j], k - 1]
            x[b, states[i], k] = A[i][i] * x[b, states[i], k - 1] + term
        for j in range(q):
            predicted = 0.0
            for i in range(g):
                predicted += HF[j][i] * x[b, states[i], k - 1]
            nu[b, measured[j], k] = z[b, measured[j], k] - predicted


def _nis_steps(whiten, nu, nis, h, b):
    """NIS[k] = Σ_i (Σ_j (L⁻¹)_ij ν_j[k])² for steps h..N-1 of run b, with S = L Lᵀ.

    The plain-Python source of the second compiled loop (:func:`_compiled`); ``whiten`` is
    L⁻¹ as a tuple of rows, summed in :func:`constant_gain_tail`'s order.
    """
    m = len(whiten)
    for k in range(h, nu.shape[2]):
        total = 0.0
        for i in range(m):
            w = 0.0
            for j in range(m):
                w += whiten[i][j] * nu[b, j, k]
            total += w * w
        nis[b, k] = total


@functools.cache
def _compiled():
    """:func:`_group_steps` and :func:`_nis_steps` compiled by numba (imported here, on first
    use: importing numba costs about 0.35 s, which whatever imports imulib.kalman without
    filtering a long record should not pay)."""
    from imulib.jit import njit

    return njit(_group_steps), njit(_nis_steps)


def _compiled_tail(groups, A, K, HF, L_inv, zT, xT, nuT, nis_values, h) -> None:
    """Steps h.. of every run by the compiled loops, the groups (axes) on ``THREADS`` threads."""
    group_steps, nis_steps = _compiled()
    jobs = []
    for states, measured in groups:
        small = (
            tuple(states.tolist()),
            tuple(measured.tolist()),
            _as_tuples(A[np.ix_(states, states)]),
            _as_tuples(K[np.ix_(states, measured)]),
            _as_tuples(HF[np.ix_(measured, states)]),
        )
        jobs += [(*small, zT, xT, nuT, h, b) for b in range(xT.shape[0])]
    share(lambda job: group_steps(*job), jobs, THREADS)
    whiten = _as_tuples(L_inv)
    for b in range(xT.shape[0]):
        nis_steps(whiten, nuT, nis_values, h, b)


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
    IKH = np.eye(model.n) - K @ H
    A = IKH @ F
    C = IKH @ Q @ IKH.T + K @ R @ K.T
    HF = H @ F
    # NIS = |L⁻¹ ν|² with S = L Lᵀ.
    # (np.linalg.inv of the small triangular factor: scipy's solve_triangular took 3-18 ms for
    # a 2 × 2 here, scipy 1.17, a third of the whole fast path's budget.)
    L_inv = np.linalg.inv(np.linalg.cholesky(S))
    plan = LinearRecursion(A, K)
    groups = _groups(A, K, HF)
    if (
        COMPILED
        and all(schur is None for _, _, schur in plan.components)
        and all(states.size and measured.size for states, measured in groups)
    ):
        # Every component a single state (the thesis's models) and every group of states
        # measured: the compiled loops, one pass.
        _compiled_tail(groups, A, K, HF, L_inv, zT, xT, nuT, nis_values, h)
        return A, 0.5 * (C + C.T)
    for part in blocks(xT.shape[2] - h):
        part = slice(h + part.start, h + part.stop)
        previous = slice(part.start - 1, part.stop - 1)
        z = np.ascontiguousarray(zT[:, :, part])  # every component's sequence contiguous
        plan.block(xT[:, :, part.start - 1], xT[:, :, part], z)
        # ν[k] = z[k] - H F x[k-1].
        nu = nuT[:, :, part]
        for i in range(model.m):
            predicted = combine(HF[i], xT[:, :, previous])
            if predicted is None:
                nu[:, i] = z[:, i]
            else:
                np.subtract(z[:, i], predicted, out=nu[:, i])
        nis = nis_values[:, part]
        nis[...] = 0.0
        for i in range(model.m):
            w = combine(L_inv[i], nu)
            w *= w
            nis += w
    return A, 0.5 * (C + C.T)
