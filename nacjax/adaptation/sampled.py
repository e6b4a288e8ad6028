"""The sampled loop of the adaptation law: when one Euler step per control tick is stable.

The law moves the command by ``Y Δâ = −Δt G s`` each tick, with ``G = P Y Yᵀ`` for the
paper's law and ``G = P Y Yᵀ / (1 + γ ‖Y‖²_F)`` normalised (:mod:`nacjax.adaptation.laws`);
the rate on joint ``i`` is ``G_ii = P ‖Y_i‖²`` (normalised: divided by ``1 + γ ‖Y‖²``).
Around a trajectory the controller tracks, the deviations obey a linear loop: per
joint, the link of inertia ``I`` on its spring ``K`` (mode ``ω = √(K/I)``, damping ratio
``ζ`` across the spring) driven by the motor ``m``, which follows the held command
``u`` through a first-order servo of time constant ``τ`` (``τ = 0``: eq. 1, ``m = u``);
the controller's

    u_k = v_k − K_s s_k,     v_{k+1} = v_k − Δt G s_k,     s_k = θ̃̇_k + Λ θ̃_k

(``v = Y δâ``, the command's adapted part) with the command held over the tick. The
loop is stable iff every eigenvalue of its one-tick map lies inside the unit circle.
:func:`loop_radius` gives that spectral radius, :func:`largest_rate` the largest scale
of ``G`` that keeps it below one: the bound on ``P ‖Y_i‖²`` for the given ``Δt``, spring
mode, servo and gains. Quasi-statically (``θ̃ = v``) the bound would be
``Δt Λ G < 2``; the spring mode and the servo's lag put it far lower.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from nacjax.plants.joints import JointLoop


def _held(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The zero-order-hold map of one tick: ``x⁺ = Φ x + Γ u``."""
    n = len(a)
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n] = a, b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n]


def loop_map(joints, dt: float, lam, ks, gain) -> np.ndarray:
    """The one-tick map of the linearised closed loop of ``joints`` (a sequence of
    :class:`JointLoop`) under the controller with ``Λ = lam``, ``K_s = ks`` (per joint)
    and the law's ``G = gain`` (``(n, n)``); its state is each joint's ``(θ̃, θ̃̇[, m̃])``
    then ``v``."""
    n = len(joints)
    lam, ks = np.broadcast_to(lam, (n,)), np.broadcast_to(ks, (n,))
    gain = np.asarray(gain, float).reshape(n, n)
    blocks = [_held(*j.continuous(), dt) for j in joints]
    sizes = [len(p) for p, _ in blocks]
    offs = np.concatenate([[0], np.cumsum(sizes)])
    nx = offs[-1]
    phi, gam, c = np.zeros((nx, nx)), np.zeros((nx, n)), np.zeros((n, nx))
    for i, (p, g) in enumerate(blocks):
        sl = slice(offs[i], offs[i + 1])
        phi[sl, sl], gam[sl, i] = p, g
        c[i, offs[i]], c[i, offs[i] + 1] = lam[i], 1.0  # s = Λ θ̃ + θ̃̇
    m = np.zeros((nx + n, nx + n))
    m[:nx, :nx] = phi - gam @ (ks[:, None] * c)  # u = v − K_s s, held
    m[:nx, nx:] = gam
    m[nx:, :nx] = -dt * gain @ c
    m[nx:, nx:] = np.eye(n)
    return m


def loop_radius(joints, dt: float, lam, ks, gain) -> float:
    """Spectral radius of :func:`loop_map`: below 1 the sampled loop is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_map(joints, dt, lam, ks, gain)))))


def largest_rate(joints, dt: float, lam, ks, shape=None, hi: float = 1e4) -> float:
    """The largest ``r`` for which the loop with ``G = r · shape`` is stable (``shape``
    ``(n, n)``, default the identity: a rate ``r`` on every joint alone). Bisection on
    :func:`loop_radius`, from a rate small enough to be stable; ``inf`` if ``hi`` is."""
    n = len(joints)
    shape = np.eye(n) if shape is None else np.asarray(shape, float)
    stable = lambda r: loop_radius(joints, dt, lam, ks, r * shape) < 1.0  # noqa: E731
    lo = 1e-6
    if not stable(lo):
        return 0.0
    if stable(hi):
        return float("inf")
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


def feedback_radius(joints, dt: float, lam, ks) -> float:
    """Spectral radius of the loop without the law (``u = −K_s s`` alone): below 1 the
    feedback is stable."""
    n = len(joints)
    return float(np.max(np.abs(np.linalg.eigvals(loop_map(joints, dt, lam, ks, 0.0)[:-n, :-n]))))


def pd_radius(joint: JointLoop, dt: float, k1: float, k2: float) -> float:
    """The same for PD's ``u = −K₁ θ̃ − K₂ θ̃̇`` on one joint (``K₂ = 0`` allowed)."""
    phi, gam = _held(*joint.continuous(), dt)
    c = np.zeros(len(phi))
    c[0], c[1] = k1, k2
    return float(np.max(np.abs(np.linalg.eigvals(phi - np.outer(gam, c)))))


def largest_feedback_gain(joints, dt: float, lam, hi: float = 1e3) -> np.ndarray:
    """Per joint, the largest ``K_s`` (with ``Λ = lam``) for which :func:`feedback_radius`
    of that joint alone stays below 1 (bisection; ``inf`` if ``hi`` is stable)."""
    lam = np.broadcast_to(np.asarray(lam, float), (len(joints),))
    out = []
    for j, lam_j in zip(joints, lam, strict=True):
        stable = lambda k: feedback_radius([j], dt, lam_j, k) < 1.0  # noqa: E731, B023
        lo, top = 0.0, hi
        if stable(top):
            out.append(float("inf"))
            continue
        for _ in range(60):
            mid = 0.5 * (lo + top)
            lo, top = (mid, top) if stable(mid) else (lo, mid)
        out.append(lo)
    return np.asarray(out)
