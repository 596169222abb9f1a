"""Natural frequencies and mode shapes of the instantaneous structure at any crank angle.

The linkage frozen at crank angle theta2 (Wang 1984 §3-5: "an instantaneous structure at every
position"): K phi = w^2 M phi with the reduced mass M and the material plus geometric
stiffness, the axial forces being the quasi-static ones at the running speed (rpm = 0 gives
the unloaded structure).  Rotating-frame terms are left out: they are what the linkage's
motion adds, not a property of the structure.  Solved for every angle at once by Cholesky
reduction on the band (physics/cholesky.py).
"""

__all__ = ['natural_frequencies']

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from fourbar_rig.physics.cholesky import generalized_eigh, generalized_eigvalsh
from fourbar_rig.physics.newmark import axial_forces_for
from fourbar_rig.physics.linkage_fe import HALF_BAND, FlexibleFourBar


@overload
def natural_frequencies(model: FlexibleFourBar, theta2: ArrayLike, rpm: float = ...,
                        count: int = ..., shapes: Literal[False] = ...) -> np.ndarray: ...


@overload
def natural_frequencies(model: FlexibleFourBar, theta2: ArrayLike, rpm: float,
                        count: int, shapes: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...


@overload
def natural_frequencies(model: FlexibleFourBar, theta2: ArrayLike, rpm: float = ...,
                        count: int = ..., *, shapes: Literal[True]
                        ) -> tuple[np.ndarray, np.ndarray]: ...


def natural_frequencies(model: FlexibleFourBar, theta2: ArrayLike, rpm: float = 0.0,
                        count: int = 6, shapes: bool = False
                        ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Lowest ``count`` natural frequencies [Hz] at each crank angle theta2 [rad] (array).

    Returns freqs (len(theta2), count) and, with shapes=True, the mode shapes
    (len(theta2), n, count) in reduced DOFs, mass-normalised.
    """
    theta2 = np.atleast_1d(np.asarray(theta2, float))
    w = rpm * 2 * np.pi / 60.0
    st = model.rigid(theta2, np.full_like(theta2, w), np.zeros_like(theta2))
    B = model.pin_element_maps(st)[0]        # the other elements' maps are the identity
    F = model.quasistatic_axial_forces(st, B) if rpm > 0 else axial_forces_for(model, st, 'none')
    p, BT = model.pin_el, np.swapaxes(B, -1, -2)
    Ks = model.k + F[..., None, None] * model.kg1            # B^T (k + F kG) B, (T, n_el, 6, 6)
    Ks[:, p] = BT @ model.k[p] @ B + F[:, p, None, None] * (BT @ model.kg1[p] @ B)
    Ms = np.broadcast_to(model.m, Ks.shape).copy()
    Ms[:, p] = BT @ model.m[p] @ B
    K, M = model.dense(Ks), model.dense(Ms)
    K, M = (0.5 * (A + np.swapaxes(A, 1, 2)) for A in (K, M))
    count = min(count, model.n)
    if shapes:
        lam, phi = generalized_eigh(K, M, HALF_BAND)
    else:
        lam = generalized_eigvalsh(K, M, HALF_BAND)
    freqs = np.sqrt(np.clip(lam[:, :count], 0.0, None)) / (2 * np.pi)
    return (freqs, phi[:, :, :count]) if shapes else freqs
