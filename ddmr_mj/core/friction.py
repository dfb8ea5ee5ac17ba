r"""Dry friction over one timestep in the wheel coordinates: joint friction loss, tyre scrub, castor drag.

Each friction acts on a velocity of the wheel coordinates :math:`u = \mathbf J\boldsymbol\omega`:
a *row* (a wheel's speed, the yaw rate) with a box :math:`|p| \le h f`, or a *disk* of two rows
(the castor's contact point, whose friction force may point anywhere in the floor plane,
:math:`|\mathbf p| \le h\mu N`, as MuJoCo's elliptic cone). With :math:`\mathbf D = \mathbf J\mathbf M^{-1}\mathbf J^\top`
and the speeds :math:`\boldsymbol\omega_f` the step reaches without friction, the impulses
minimise :math:`\tfrac12\mathbf p^\top\mathbf D\mathbf p - \mathbf p^\top(\mathbf u_f - \mathbf u^*)`
over those sets: the optimality conditions are Coulomb's law about the stuck target
:math:`\mathbf u^*` (zero for hard friction, :func:`stuck_target` for MuJoCo's soft one). The
derivation is in ``docs/derivation.md``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.kernels import clip, kernel

_SWEEPS = 1000  # block Gauss-Seidel sweeps at most, where a disk is present
_TOLERANCE = 1e-13  # [relative] change of the impulses that ends the sweeps


def stuck_target(start_velocity, free_velocity, impedance: float, damping_rate: float, timestep: float):
    r"""MuJoCo's soft target for a friction row's velocity over one step (see :func:`friction_impulse`).

    With impedance :math:`d` and reference damping rate :math:`b`, the constrained acceleration
    is :math:`(1-d)\,a_{free} - d\,b\,u`, so :math:`u^* = u + (1-d)(u_f-u) - h\,d\,b\,u`;
    :math:`d = 1` is hard Coulomb friction (:math:`u^* = 0`).
    """
    target = start_velocity + (1 - impedance) * (free_velocity - start_velocity)
    return target - timestep * impedance * damping_rate * start_velocity


class DryFriction:
    r"""The dry-friction rows of one robot, set up once (the per-step solve is :meth:`impulse`).

    Everything that stays constant is prepared here: each active set's stuck block inverted, each
    disk's block diagonalised. The per-step solve is compiled (:mod:`ddmr_mj.core.kernels`) and
    takes each robot of a batch on its own, so a robot's impulses do not depend on its batch-mates.

    Args:
        inverse_inertia: :math:`\mathbf M^{-1}`, (2, 2).
        rows: :math:`\mathbf J`, (n, 2), one velocity of the wheel coordinates per row.
        disks: pairs (i, j) of rows that form one isotropic 2-D friction (a castor's contact).
    """

    def __init__(self, inverse_inertia: np.ndarray, rows: np.ndarray, disks=()):
        self.rows = np.asarray(rows, dtype=float)
        self.disks = tuple(tuple(d) for d in disks)
        self.delassus = self.rows @ inverse_inertia @ self.rows.T  # row velocity change per unit impulse
        n = len(self.rows)
        # Every active set of the exact solve (no disk): its signs, and the inverse of its stuck block
        # embedded in an (n, n) matrix that is zero outside the stuck rows and columns.
        combinations = list(itertools.product((0.0, -1.0, 1.0), repeat=n)) if not self.disks else []
        self._signs = np.array(combinations, dtype=float).reshape(len(combinations), n)
        self._stuck_inverses = np.zeros((len(combinations), n, n))
        for signs, inverse in zip(self._signs, self._stuck_inverses):
            free = signs == 0
            if free.any():
                inverse[np.ix_(free, free)] = np.linalg.pinv(self.delassus[np.ix_(free, free)])
        self._gauss_seidel = _GaussSeidelBlocks(self.delassus, self.disks)

    def impulse(self, free_velocity: np.ndarray, impulse_limit: np.ndarray, target: np.ndarray) -> np.ndarray:
        r"""One step's dry-friction impulses :math:`\mathbf p` [N m s], (batch, n), on n friction rows.

        Row :math:`k` is a velocity :math:`u_k = \mathbf j_k^\top\boldsymbol\omega` of the wheel
        coordinates (a wheel's speed for joint friction loss; the yaw rate for tyre scrub). From the
        speeds :math:`\boldsymbol\omega_f` the step reaches without friction, the impulses give
        :math:`\boldsymbol\omega^+ = \boldsymbol\omega_f - \mathbf M^{-1}\mathbf J^\top\mathbf p`
        with, per row, either *stuck*: :math:`u^+_k = u^*_k`, :math:`|p_k| \le h f_k`, or *sliding*:
        :math:`p_k = \pm h f_k` and :math:`\pm(u^+_k - u^*_k) \ge 0` (Coulomb's law). That is a linear
        complementarity problem with matrix :math:`\mathbf J\mathbf M^{-1}\mathbf J^\top`, positive
        semi-definite, so the speeds it gives are unique (the impulses too where the rows are
        independent); it is solved exactly by trying every active set (3^n, their stuck blocks
        inverted once in the constructor). With a disk (limited by ``impulse_limit[:, i]`` of its
        first row) it is solved by block Gauss-Seidel instead, each block exactly.

        Args:
            free_velocity: :math:`\boldsymbol\omega_f`, (batch, 2) [rad/s].
            impulse_limit: :math:`h f_k`, (n,) or (batch, n) [N m s].
            target: :math:`u^*_k`, (batch, n) (:func:`stuck_target`; zero for hard friction).
        """
        free_velocity = np.asarray(free_velocity, dtype=float)
        batch, n = free_velocity.shape[0], len(self.rows)
        impulse_limit = kernels.rows_of(np.broadcast_to(np.asarray(impulse_limit, dtype=float), (batch, n)))
        target = kernels.rows_of(np.broadcast_to(np.asarray(target, dtype=float), (batch, n)))
        bias = kernels.rows_of(free_velocity @ self.rows.T - target)
        if self.disks:
            return self._gauss_seidel.solve(bias, impulse_limit, _SWEEPS)
        result, solved = _active_set_rows(bias, target, impulse_limit, self._signs, self._stuck_inverses, self.delassus)
        if not solved.all():  # round-off defeated every active set's test: solve those robots iteratively
            result[~solved] = self._gauss_seidel.solve(bias[~solved], impulse_limit[~solved], _SWEEPS)
        return result


def friction_impulse(
    free_velocity: np.ndarray,
    inverse_inertia: np.ndarray,
    rows: np.ndarray,
    impulse_limit: np.ndarray,
    target: np.ndarray,
    disks=(),
) -> np.ndarray:
    """:meth:`DryFriction.impulse` for a problem solved once (builds the :class:`DryFriction`)."""
    return DryFriction(inverse_inertia, rows, disks).impulse(free_velocity, impulse_limit, target)


@kernel
def _dot(a, b) -> float:
    """a . b of two 1-D arrays, summed in order (Numba's ``@`` would call BLAS, through SciPy)."""
    total = 0.0
    for k in range(len(a)):
        total += a[k] * b[k]
    return total


@kernel
def _active_set_rows(bias, target, limit, signs, stuck_inverses, delassus):
    """The exact solve, robot by robot: the first active set whose impulses pass Coulomb's tests.

    ``bias`` is u_f - u* per row (``target`` u*); a set's fixed rows take +-h f, its stuck rows reach their target.
    Returns the impulses (batch, n) and whether a set passed (batch,).
    """
    batch, n = bias.shape
    result = np.zeros((batch, n))
    solved = np.zeros(batch, dtype=np.bool_)
    impulse, rest = np.empty(n), np.empty(n)
    for i in range(batch):
        for s in range(len(signs)):
            for k in range(n):
                impulse[k] = signs[s, k] * limit[i, k] if signs[s, k] != 0 else 0.0
            for k in range(n):
                rest[k] = bias[i, k] - _dot(delassus[k], impulse)
            for k in range(n):
                if signs[s, k] == 0:  # stuck: the impulse that brings the row to its target
                    impulse[k] = _dot(stuck_inverses[s, k], rest)
            valid = True
            for k in range(n):
                after = bias[i, k] - _dot(delassus[k], impulse)  # the row's velocity after, less its target
                if signs[s, k] == 0:
                    valid &= abs(impulse[k]) <= limit[i, k] * (1 + 1e-9) + 1e-15
                    valid &= abs(after) <= 1e-9 * (1 + abs(target[i, k]))
                else:
                    valid &= signs[s, k] * after >= -1e-12
            if valid:
                for k in range(n):  # element by element: an array copy compiles its shape checks (seconds)
                    result[i, k] = impulse[k]
                solved[i] = True
                break
    return result, solved


class _GaussSeidelBlocks:
    """Block Gauss-Seidel over boxes and disks: the blocks of a delassus matrix and their constant
    parts (each disk's block diagonalised once), for :func:`_gauss_seidel_rows`.

    Rows whose own delassus entry is zero (and that are in no disk) carry no impulse.
    """

    def __init__(self, delassus: np.ndarray, disks):
        in_disk = {i for d in disks for i in d}
        singles = [(k, -1) for k in range(len(delassus)) if k not in in_disk and delassus[k, k] > 0]
        self.delassus = np.ascontiguousarray(delassus)
        self.blocks = np.array([tuple(d) for d in disks] + singles, dtype=np.int64).reshape(-1, 2)
        count = len(self.blocks)
        self.eigenvalues, self.vectors = np.zeros((count, 2)), np.zeros((count, 2, 2))
        self.pseudo_inverses, self.singular = np.zeros((count, 2, 2)), np.zeros(count, dtype=np.bool_)
        for b, (i, j) in enumerate(self.blocks):
            if j < 0:
                continue
            block = delassus[np.ix_((i, j), (i, j))]
            eigenvalues, self.vectors[b] = np.linalg.eigh(block)
            self.eigenvalues[b] = np.maximum(eigenvalues, 0.0)
            self.pseudo_inverses[b] = np.linalg.pinv(block)
            self.singular[b] = self.eigenvalues[b, 0] <= 1e-12 * max(self.eigenvalues[b, 1], 1e-300)

    def solve(self, bias: np.ndarray, limit: np.ndarray, sweeps: int) -> np.ndarray:
        """argmin 1/2 p'Dp - p'bias over the boxes and disks, (batch, n); a disk's radius is the limit of its first row."""
        return _gauss_seidel_rows(
            kernels.rows_of(bias),
            kernels.rows_of(limit),
            self.delassus,
            self.blocks,
            self.eigenvalues,
            self.vectors,
            self.pseudo_inverses,
            self.singular,
            1 if len(self.blocks) == 1 else sweeps,  # one block alone is solved exactly in one sweep
        )


@kernel
def _gauss_seidel_rows(bias, limit, delassus, blocks, eigenvalues, vectors, pseudo_inverses, singular, sweeps):
    """Minimise 1/2 p'Dp - p'bias one block at a time, each exactly, robot by robot, until the
    impulses change by at most ``_TOLERANCE`` of their size (or ``sweeps`` sweeps)."""
    batch, n = bias.shape
    result = np.zeros((batch, n))
    previous = np.empty(n)
    for i in range(batch):
        impulse = result[i]
        for _ in range(sweeps):
            for k in range(n):
                previous[k] = impulse[k]
            for b in range(len(blocks)):
                first, second = blocks[b, 0], blocks[b, 1]
                # The block's own rows: the bias less what every other row's impulse does to them.
                own = bias[i, first] - _dot(delassus[first], impulse) + delassus[first, first] * impulse[first]
                if second < 0:
                    impulse[first] = clip(own / delassus[first, first], -limit[i, first], limit[i, first])
                    continue
                own += delassus[first, second] * impulse[second]
                other = bias[i, second] - _dot(delassus[second], impulse)
                other += delassus[second, first] * impulse[first] + delassus[second, second] * impulse[second]
                impulse[first], impulse[second] = _disk_solve(
                    eigenvalues[b], vectors[b], pseudo_inverses[b], singular[b], own, other, limit[i, first]
                )
            size = change = 0.0
            for k in range(n):
                size, change = max(size, abs(impulse[k])), max(change, abs(impulse[k] - previous[k]))
            if change <= _TOLERANCE * (size + 1e-300):
                break
    return result


@kernel
def _disk_solve(eigenvalues, vectors, pseudo_inverse, singular, r0, r1, radius):
    """argmin 1/2 q'Aq - q'r over |q| <= c: A q = r inside, else (A + l I) q = r with |q| = c.

    A (its eigen-decomposition and pseudo-inverse given) is positive semi-definite: singular for a
    castor on the axle (x_c = 0); a zero radius gives zero.
    """
    if not radius > 0:
        return 0.0, 0.0
    inside0 = pseudo_inverse[0, 0] * r0 + pseudo_inverse[0, 1] * r1
    inside1 = pseudo_inverse[1, 0] * r0 + pseudo_inverse[1, 1] * r1
    out = math.hypot(inside0, inside1) > radius
    if singular:  # the unconstrained minimum is unbounded along the null direction unless r is orthogonal to it
        out |= abs(r0 * vectors[0, 0] + r1 * vectors[1, 0]) > 1e-12 * (1.0 + math.hypot(r0, r1))
    if not out:
        return inside0, inside1
    projected0 = r0 * vectors[0, 0] + r1 * vectors[1, 0]  # components along A's eigenvectors
    projected1 = r0 * vectors[0, 1] + r1 * vectors[1, 1]
    e0, e1 = eigenvalues[0], eigenvalues[1]
    # Newton on the secular equation 1/|q(l)| = 1/c (More and Sorensen): from l at or just above
    # 0, where |q| > c, it increases l monotonically to the root.
    lam = 1e-12 * max(e1, 1e-300) if singular else 0.0
    for _ in range(50):
        s0, s1 = e0 + lam, e1 + lam
        size = math.hypot(projected0 / s0, projected1 / s1)
        slope = -(projected0**2 / s0**3 + projected1**2 / s1**3) / size  # d|q|/dl
        step = -(1.0 / size - 1.0 / radius) / (-slope / size**2)
        lam += step
        if abs(step) <= 1e-14 * (1.0 + lam):
            break
    q0, q1 = projected0 / (e0 + lam), projected1 / (e1 + lam)
    return q0 * vectors[0, 0] + q1 * vectors[0, 1], q0 * vectors[1, 0] + q1 * vectors[1, 1]
