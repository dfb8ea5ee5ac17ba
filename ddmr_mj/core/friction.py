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

import numpy as np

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

    Args:
        inverse_inertia: :math:`\mathbf M^{-1}`, (2, 2).
        rows: :math:`\mathbf J`, (n, 2), one velocity of the wheel coordinates per row.
        disks: pairs (i, j) of rows that form one isotropic 2-D friction (a castor's contact).
    """

    def __init__(self, inverse_inertia: np.ndarray, rows: np.ndarray, disks=()):
        self.rows = np.asarray(rows, dtype=float)
        self.disks = tuple(tuple(d) for d in disks)
        self.delassus = self.rows @ inverse_inertia @ self.rows.T  # row velocity change per unit impulse
        # Every active set of the exact solve, with the inverse of its stuck block (constant).
        self._active_sets = []
        for signs in itertools.product((0.0, -1.0, 1.0), repeat=len(self.rows)) if not self.disks else ():
            signs = np.array(signs)
            fixed, free = signs != 0, signs == 0
            inverse = np.linalg.pinv(self.delassus[np.ix_(free, free)]) if free.any() else None
            self._active_sets.append((signs, fixed, free, inverse))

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
        rows, delassus = self.rows, self.delassus
        impulse_limit = np.broadcast_to(np.asarray(impulse_limit, dtype=float), (free_velocity.shape[0], len(rows)))
        if self.disks:
            return _block_gauss_seidel(delassus, free_velocity @ rows.T - target, impulse_limit, self.disks)
        result = np.zeros((free_velocity.shape[0], len(rows)))
        solved = np.zeros(free_velocity.shape[0], dtype=bool)
        row_velocity = free_velocity @ rows.T
        for signs, fixed, free, inverse in self._active_sets:
            impulse = np.zeros_like(result)
            impulse[:, fixed] = signs[fixed] * impulse_limit[:, fixed]
            if inverse is not None:
                # Stuck rows reach their target: solve for their impulses given the fixed ones.
                rest = row_velocity - impulse @ delassus.T - target
                impulse[:, free] = rest[:, free] @ inverse.T
            after = row_velocity - impulse @ delassus.T
            valid = np.all(np.abs(impulse[:, free]) <= impulse_limit[:, free] * (1 + 1e-9) + 1e-15, axis=1)
            valid &= np.all(np.abs((after - target)[:, free]) <= 1e-9 * (1 + np.abs(target[:, free])), axis=1)
            if fixed.any():
                valid &= np.all(signs[fixed] * (after - target)[:, fixed] >= -1e-12, axis=1)
            take = valid & ~solved
            result[take] = impulse[take]
            solved |= take
        if not solved.all():  # round-off defeated every active set's test: solve those robots iteratively
            rest = ~solved
            bias = (free_velocity[rest] @ rows.T) - target[rest]
            result[rest] = _block_gauss_seidel(delassus, bias, impulse_limit[rest], (), sweeps=_SWEEPS)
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


def _block_gauss_seidel(delassus, bias, limit, disks, sweeps: int | None = None) -> np.ndarray:
    """Minimise 1/2 p'Dp - p'bias over boxes and disks, one block at a time, each block exactly.

    Rows whose limit is zero carry no impulse. One block alone is solved exactly in one sweep.
    """
    blocks = [list(d) for d in disks]
    in_disk = {i for d in disks for i in d}
    blocks += [[k] for k in range(len(delassus)) if k not in in_disk and delassus[k, k] > 0]
    impulse = np.zeros_like(bias)
    for _ in range(1 if len(blocks) == 1 else sweeps or _SWEEPS):
        previous = impulse.copy()
        for block in blocks:
            others = bias[:, block] - impulse @ delassus[block].T + impulse[:, block] @ delassus[np.ix_(block, block)].T
            if len(block) == 1:
                k = block[0]
                impulse[:, k] = np.clip(others[:, 0] / delassus[k, k], -limit[:, k], limit[:, k])
            else:
                impulse[:, block] = _disk_solve(delassus[np.ix_(block, block)], others, limit[:, block[0]])
        scale = np.max(np.abs(impulse)) + 1e-300
        if np.max(np.abs(impulse - previous)) <= _TOLERANCE * scale:
            break
    return impulse


def _disk_solve(matrix: np.ndarray, rhs: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """argmin 1/2 q'Aq - q'r over |q| <= c, (batch, 2): A q = r inside, else (A + l I) q = r with |q| = c.

    A is positive semi-definite (singular for a castor on the axle, x_c = 0); a zero radius gives zero.
    """
    eigenvalues, vectors = np.linalg.eigh(matrix)
    eigenvalues = np.maximum(eigenvalues, 0.0)
    inside = rhs @ np.linalg.pinv(matrix).T
    norm = np.linalg.norm(inside, axis=1)
    out = norm > radius
    singular = eigenvalues[0] <= 1e-12 * max(eigenvalues[1], 1e-300)
    if singular:  # the unconstrained minimum is unbounded along the null direction unless r is orthogonal to it
        out |= np.abs(rhs @ vectors[:, 0]) > 1e-12 * (1.0 + np.linalg.norm(rhs, axis=1))
    out &= radius > 0
    result = np.where((radius > 0)[:, None], inside, 0.0)
    if not out.any():
        return result
    r, c = rhs[out], radius[out]
    projected = r @ vectors  # components along A's eigenvectors
    # Newton on the secular equation 1/|q(l)| = 1/c (More and Sorensen): from l at or just above
    # 0, where |q| > c, it increases l monotonically to the root.
    lam = np.full(len(r), 1e-12 * max(eigenvalues[1], 1e-300) if singular else 0.0)
    for _ in range(50):
        shifted = eigenvalues + lam[:, None]
        size = np.linalg.norm(projected / shifted, axis=1)
        slope = -np.sum(projected**2 / shifted**3, axis=1) / size  # d|q|/dl
        step = -(1.0 / size - 1.0 / c) / (-slope / size**2)
        lam = lam + step
        if np.all(np.abs(step) <= 1e-14 * (1.0 + lam)):
            break
    result[out] = (projected / (eigenvalues + lam[:, None])) @ vectors.T
    return result
