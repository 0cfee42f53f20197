"""Mueller algebra: Stokes rotation, Jones → Mueller, realizability (Cloude coherency matrix).

Stokes convention (DESIGN §3): with the Jones vector E = (Es, Ep), S_k = E† σ_k E for
σ0 = I, σ1 = diag(1, −1), σ2 = [[0, 1], [1, 0]], σ3 = [[0, −i], [i, 0]]. A Jones matrix
J = [[a, b], [c, d]] (rows: output s, p; columns: input s, p) has Mueller matrix
M_kl = ½ tr(J† σ_k J σ_l), written out in :func:`jones_to_mueller_components`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = [
    "stokes_rotation",
    "jones_to_mueller_components",
    "jones_pairs_to_mueller_components",
    "stack_mueller",
    "coherency_matrix",
    "coherency_eigenvalues",
]


def stokes_rotation(eta):
    """R(η) = [[1,0,0,0],[0,c2,s2,0],[0,−s2,c2,0],[0,0,0,1]] with c2 = cos 2η, s2 = sin 2η."""
    c2, s2 = jnp.cos(2 * eta), jnp.sin(2 * eta)
    one, zero = jnp.ones_like(c2), jnp.zeros_like(c2)
    return jnp.stack(
        [
            jnp.stack([one, zero, zero, zero], -1),
            jnp.stack([zero, c2, s2, zero], -1),
            jnp.stack([zero, -s2, c2, zero], -1),
            jnp.stack([zero, zero, zero, one], -1),
        ],
        -2,
    )


def jones_to_mueller_components(a, b, c, d):
    """The 16 Mueller elements (dict keyed by (row, col)) of the Jones matrix [[a, b], [c, d]]."""
    return jones_pairs_to_mueller_components(*((z.real, z.imag) for z in map(jnp.asarray, (a, b, c, d))))


def _abs2(z):
    return z[0] * z[0] + z[1] * z[1]


def _mul_conj(z, w):
    """z w* as a (re, im) pair."""
    return z[0] * w[0] + z[1] * w[1], z[1] * w[0] - z[0] * w[1]


def jones_pairs_to_mueller_components(a, b, c, d):
    """:func:`jones_to_mueller_components` for elements given as (re, im) pairs (real arithmetic,
    which XLA fuses; complex dtypes split the computation into many loops)."""
    aa, bb, cc, dd = (_abs2(z) for z in (a, b, c, d))
    ab, cd = _mul_conj(a, b), _mul_conj(c, d)
    ac, bd = _mul_conj(a, c), _mul_conj(b, d)
    ad, bc = _mul_conj(a, d), _mul_conj(b, c)
    return {
        (0, 0): 0.5 * (aa + bb + cc + dd),
        (0, 1): 0.5 * (aa - bb + cc - dd),
        (0, 2): ab[0] + cd[0],
        (0, 3): ab[1] + cd[1],
        (1, 0): 0.5 * (aa + bb - cc - dd),
        (1, 1): 0.5 * (aa - bb - cc + dd),
        (1, 2): ab[0] - cd[0],
        (1, 3): ab[1] - cd[1],
        (2, 0): ac[0] + bd[0],
        (2, 1): ac[0] - bd[0],
        (2, 2): ad[0] + bc[0],
        (2, 3): ad[1] - bc[1],
        (3, 0): -(ac[1] + bd[1]),
        (3, 1): -(ac[1] - bd[1]),
        (3, 2): -(ad[1] + bc[1]),
        (3, 3): ad[0] - bc[0],
    }


def stack_mueller(components: dict, shape) -> jnp.ndarray:
    """Assemble a (..., 4, 4) array from a sparse dict of elements; absent elements are 0."""
    zero = jnp.zeros(shape)
    rows = [
        jnp.stack([jnp.broadcast_to(components.get((i, j), zero), shape) for j in range(4)], -1)
        for i in range(4)
    ]
    return jnp.stack(rows, -2)


_PAULI = np.array(
    [
        [[1, 0], [0, 1]],
        [[1, 0], [0, -1]],
        [[0, 1], [1, 0]],
        [[0, -1j], [1j, 0]],
    ],
    dtype=complex,
)


def coherency_matrix(M):
    """Cloude coherency (covariance) matrix H = ¼ Σ_kl M_kl (σ_k ⊗ σ_l*) (numpy, (..., 4, 4)).

    A Mueller matrix is physically realizable (a convex sum of non-depolarizing ones) iff H is
    positive semidefinite; H is Hermitian with trace M00.
    """
    M = np.asarray(M, dtype=float)
    basis = np.einsum("kab,lcd->klacbd", _PAULI, _PAULI.conj()).reshape(4, 4, 4, 4)
    return 0.25 * np.einsum("...kl,klij->...ij", M, basis)


def coherency_eigenvalues(M):
    """Eigenvalues (ascending) of :func:`coherency_matrix`; realizable iff all ≥ 0."""
    return np.linalg.eigvalsh(coherency_matrix(M))
