"""The adaptation law's sampled-loop bound against the loop simulated by an ODE solver:
the spring, the servo and the damping integrated by scipy between ticks, the command
held, the law's Euler step at each tick."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nacjax.adaptation.sampled import (
    JointLoop,
    feedback_radius,
    largest_feedback_gain,
    largest_rate,
    loop_radius,
)

JOINT = JointLoop(inertia=0.4, stiffness=900.0, damping_ratio=0.05, servo_tau=0.08)
DT, LAM, KS = 0.01, 5.0, 0.05


def _simulate(joint, rate, ticks=400, ks=KS):
    """Peak of |s| over the last 50 ticks / over the first 50, from a small offset
    (``rate = 0``: the feedback ``u = −K_s s`` alone)."""
    c = 2.0 * joint.damping_ratio * np.sqrt(joint.stiffness * joint.inertia)
    tau, K, inertia = joint.servo_tau, joint.stiffness, joint.inertia

    def f(t, x, u):
        q, qd, m = x
        if tau == 0:  # the command on the spring at once; the damping to the ground
            return [qd, (K * (u - q) - c * qd) / inertia, 0.0]
        md = (u - m) / tau
        return [qd, (K * (m - q) + c * (md - qd)) / inertia, md]

    x, v, s_log = np.array([1e-3, 0.0, 0.0]), 0.0, []
    for _ in range(ticks):
        s = LAM * x[0] + x[1]
        u = v - ks * s
        v = v - DT * rate * s
        x = solve_ivp(f, (0.0, DT), x, args=(u,), rtol=1e-10, atol=1e-13).y[:, -1]
        s_log.append(abs(s))
    s_log = np.asarray(s_log)
    return s_log[-50:].max() / s_log[:50].max()


def test_the_bound_separates_decay_from_growth_in_the_simulated_loop():
    r = largest_rate([JOINT], DT, LAM, KS)
    assert 0 < r < 2 / (DT * LAM)  # below the quasi-static bound: the mode and the servo
    assert _simulate(JOINT, 0.8 * r) < 0.5
    assert _simulate(JOINT, 1.25 * r) > 2.0


def test_the_radius_is_one_at_the_bound_and_a_stiff_joint_gives_the_one_tick_delay_limit():
    r = largest_rate([JOINT], DT, LAM, KS)
    assert loop_radius([JOINT], DT, LAM, KS, [[r]]) == pytest.approx(1.0, abs=1e-6)
    # a stiff, well-damped spring settles within the tick: θ̃_k = u_{k−1}, so
    # v_{k+1} = v_k − Δt Λ r v_{k−1}, stable iff Δt Λ r < 1 (half the static 2)
    stiff = JointLoop(inertia=0.4, stiffness=4e6, damping_ratio=0.7)
    assert largest_rate([stiff], DT, LAM, 0.0) == pytest.approx(1 / (DT * LAM), rel=0.02)


def test_uncoupled_joints_are_bounded_by_the_weakest_and_bad_input_is_refused():
    """``G = r I``: the loop is block-diagonal, its bound the smaller of the joints'."""
    two = [JOINT, JointLoop(inertia=0.2, stiffness=600.0, damping_ratio=0.1, servo_tau=0.05)]
    alone = [largest_rate([j], DT, LAM, KS) for j in two]
    assert largest_rate(two, DT, LAM, KS) == pytest.approx(min(alone), rel=1e-6)
    with pytest.raises(ValueError, match="inertia > 0"):
        JointLoop(inertia=0.0, stiffness=1.0)


@pytest.mark.parametrize(
    "joint",
    [
        JointLoop(inertia=0.05, stiffness=900.0),  # a light link on a stiff, bare spring
        JointLoop(inertia=0.02, stiffness=400.0, damping_ratio=7.0),  # an overdamped servo
        JOINT,  # spring, servo and a little damping across the spring
    ],
)
def test_the_feedback_bound_separates_decay_from_growth_in_the_simulated_loop(joint):
    """The law off: the largest ``K_s`` the held command carries, against the loop
    integrated by scipy; the radius just inside it is below one."""
    k = largest_feedback_gain([joint], DT, LAM)[0]
    assert 0 < k < np.inf
    assert (
        feedback_radius([joint], DT, LAM, 0.9 * k)
        < 1.0
        < feedback_radius([joint], DT, LAM, 1.1 * k)
    )
    assert _simulate(joint, 0.0, ks=0.8 * k) < 0.5
    assert _simulate(joint, 0.0, ks=1.25 * k) > 2.0


def test_pd_radius_is_the_feedback_radius_and_takes_k2_zero():
    """PD's ``−K₁ θ̃ − K₂ θ̃̇`` is ``K_s = K₂``, ``Λ = K₁/K₂``; with ``K₂ = 0`` (position
    feedback alone) the radius still separates decay from growth in the loop integrated
    by scipy."""
    from nacjax.adaptation.sampled import pd_radius

    assert pd_radius(JOINT, DT, 0.2, 0.1) == pytest.approx(feedback_radius([JOINT], DT, 2.0, 0.1))
    bare = JointLoop(inertia=0.05, stiffness=900.0, damping_ratio=0.02)
    K, inertia, c = bare.stiffness, bare.inertia, 2 * 0.02 * np.sqrt(900.0 * 0.05)

    def grows(k1):
        x, peaks = np.array([1e-3, 0.0]), []
        for _ in range(300):
            u = -k1 * x[0]
            f = lambda t, y: [y[1], (K * (u - y[0]) - c * y[1]) / inertia]  # noqa: E731, B023
            x = solve_ivp(f, (0.0, DT), x, rtol=1e-10, atol=1e-13).y[:, -1]
            peaks.append(abs(x[0]))
        return max(peaks[-50:]) > max(peaks[:50])

    assert pd_radius(bare, DT, 0.02, 0.0) < 1.0 < pd_radius(bare, DT, 0.5, 0.0)
    assert not grows(0.02) and grows(0.5)
