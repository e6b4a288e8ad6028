"""Gradients through the closed loop (``nacjax tune``): the gradient of the paper's
metric against central finite differences of the same rollouts, for the fast loop
alone and with slow updates (Adam steps) inside; reverse mode equal to forward mode;
the command end to end; what it refuses."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import ClassVar

import jax
import numpy as np
import pytest

from nacjax import _xla
from nacjax import experiments as ex
from nacjax.cli import main as cli_main
from nacjax.scenario.program import batch_inputs
from nacjax.tuning import (
    closed_loop_loss,
    differentiable,
    gradient_check,
    param_space,
    trajectories,
    value_and_grad,
)

sys.path.insert(0, str(Path(__file__).parent))
from sweep_cases import BASE  # noqa: E402

# 4 s of the pendulum scenario whose two slow updates (2 s, 3 s) are accepted: the
# metric depends on the slow update's learning rate through its Adam steps
WITH_UPDATES = {**BASE, "slow_period_s": 1.0, "learning_rate": 1e-4, "update_steps": 50}


@dataclasses.dataclass(frozen=True)
class FastOnly(ex.PendulumFriction):
    """The pendulum scenario as a fast loop alone (no buffer, no slow loop)."""

    name: ClassVar[str] = "pendulum-fast-only"
    slow_loop: ClassVar[bool] = False


def _check(config, params, mode="forward", n=3, step=1e-2, directions=None):
    """``(value, grad, check, health)``; ``step`` a tuple: one check per step."""
    batch = trajectories(config, [1, 2])
    inputs, schedule = batch_inputs(batch)
    one = jax.tree_util.tree_map(lambda x: x[0], (inputs, schedule))
    space = param_space(params, *one)
    z = space.read(*one)
    _, loss = closed_loop_loss(config, space, mode)
    f = _xla.jit(value_and_grad(loss, mode))
    (value, health), grad = f(z, inputs, schedule)
    value_of = lambda x: f(x, inputs, schedule)[0][0]  # noqa: E731
    checks = [
        gradient_check(value_of, z, grad, n, h, seed=0, directions=directions)
        for h in np.atleast_1d(step)
    ]
    check = checks if isinstance(step, tuple) else checks[0]
    return float(value), np.asarray(grad), check, health


# the fast loop over 2 s (the friction switch and the adaptation's start at 1 s inside):
# one forward-mode program, shared by the finite-difference check and the reverse mode
FAST_PARAMS = ["controller.lam", "controller.ks", "law.P"]


@pytest.fixture(scope="module")
def fast_loop():
    """``(config, _check's result)`` of the fast loop's forward-mode gradient."""
    config = ex.with_overrides(FastOnly(), {**BASE, "duration_s": 2.0})
    return config, _check(config, FAST_PARAMS)


def test_gradient_of_the_fast_loop_matches_finite_differences(fast_loop):
    _, (value, grad, check, health) = fast_loop
    assert np.all(np.asarray(health.finite)) and value > 0
    assert check["max_rel_error"] <= 1e-2, check
    # the directions checked are not ones the loss hardly sees
    assert min(abs(d["finite_difference"]) for d in check["directions"]) > 1e-3, check
    assert np.all(grad != 0)


# the tangent rollouts of the truncation tests: one configuration (1 s, the adaptation on
# from the start, so that P acts at once), each program compiled once and shared
TRUNCATION = {**BASE, "duration_s": 1.0, "adapt_on_s": 0.0}


@pytest.fixture(scope="module")
def tangents():
    """``tangents(truncate_ticks, truncate_law_ticks=None) -> (e, de/dlam, de/dP)`` of one
    rollout (each ``(ticks,)``, the derivatives along all-ones tangents), one program per
    pair of windows, the two tangents in it side by side (``vmap``)."""
    import functools

    import jax.numpy as jnp

    from nacjax.loops.fast import make_rollout

    config = differentiable(ex.with_overrides(FastOnly(), TRUNCATION))
    plant = config.make_plant()
    controller = config.make_controller(plant)
    inputs, _ = config.traced_inputs(plant)
    lam, P = inputs.gains.adaptive.lam, inputs.gains.adaptation.P

    @functools.cache
    def of(truncate_ticks, truncate_law_ticks=None):
        loop = dataclasses.replace(
            config.loop(), truncate_ticks=truncate_ticks, truncate_law_ticks=truncate_law_ticks
        )
        rollout = make_rollout(plant, controller, loop)

        def errors(lam, P):
            gains = inputs.gains.replace(
                adaptive=inputs.gains.adaptive.replace(lam=lam),
                adaptation=inputs.gains.adaptation.replace(P=P),
            )
            return rollout(inputs.replace(gains=gains))[1].e

        ones, zeros = (
            (jnp.ones_like(lam), jnp.ones_like(P)),
            (jnp.zeros_like(lam), jnp.zeros_like(P)),
        )
        along = jax.tree_util.tree_map(
            lambda *x: jnp.stack(x), (ones[0], zeros[1]), (zeros[0], ones[1])
        )
        e, de = _xla.jit(jax.vmap(lambda t: jax.jvp(errors, (lam, P), t)))(along)
        e, de = np.asarray(e)[0, :, 0], np.asarray(de)[:, :, 0]
        return e, de[0], de[1]

    return of


def test_truncated_derivatives_start_at_zero_in_every_window(tangents):
    """``truncate_ticks``: the same rollout, its state's derivatives cut where each
    window starts (the error there depends on the carried state alone) and not
    elsewhere."""
    e_full, full, _ = tangents(0)
    e_cut, cut, _ = tangents(20)
    np.testing.assert_array_equal(e_full, e_cut)  # same values
    starts = np.arange(100) % 20 == 0
    assert np.all(cut[starts] == 0) and np.all(full[starts][1:] != 0)
    # the first window is exact (to float32 rounding: the two programs, each with both
    # tangents side by side, fuse differently)
    np.testing.assert_allclose(cut[:20], full[:20], rtol=1e-6, atol=1e-12)
    assert np.all(cut[~starts][1:] != 0)


def test_a_window_of_its_own_for_a_hat_carries_its_derivative_past_the_plant_cuts(tangents):
    """``truncate_law_ticks``: the plant's derivatives are cut where each of its windows
    starts (the error there has none), ``â``'s only at its own. The derivative with
    respect to the law's ``P``, which acts through ``â``, then differs from the one with
    both cut together after each plant cut inside ``â``'s window, and is the same in the
    plant window that starts with ``â``'s cut. The values are the same (to rounding)."""
    e_both, _, de_both = tangents(20)  # both every 20 ticks
    e_40, _, de_40 = tangents(20, 40)
    np.testing.assert_allclose(e_40, e_both, rtol=1e-5, atol=1e-7)  # float32 rounding
    starts = np.arange(100) % 20 == 0
    for de in (de_both, de_40):
        assert np.all(de[starts] == 0) and np.all(de[2:20] != 0)  # P acts from tick 2
    np.testing.assert_allclose(de_40[:20], de_both[:20], rtol=1e-5)  # the first window

    # past a plant cut inside â's window (ticks 20, 60) the derivative â carried acts;
    # in the plant window that starts with â's cut (ticks 40-59) it is the same
    def differs(de, start):
        w = slice(start + 1, start + 20)
        return np.max(np.abs(de[w] - de_both[w])) > 0.05 * np.max(np.abs(de_both[w]))

    assert differs(de_40, 20) and differs(de_40, 60) and not differs(de_40, 40)
    np.testing.assert_allclose(de_40[40:60], de_both[40:60], rtol=1e-3, atol=1e-9)
    config = ex.with_overrides(FastOnly(), TRUNCATION)
    with pytest.raises(ValueError, match="truncate_law_ticks"):
        dataclasses.replace(config.loop(), truncate_law_ticks=-1)


def test_a_huge_gradient_still_moves_adam_along_its_direction():
    """A gradient of 1e20 (an exploding tangent) squared overflows Adam's float32 second
    moment, and every step is zero from then on; ``tame`` scales it down first, so
    Adam's first step is ``-lr · sign(g)`` as for any gradient, and a sane gradient is
    left as it is."""
    import jax.numpy as jnp
    import optax

    from nacjax.tuning.tune import tame

    g = jnp.array([1e20, -3e19, 0.0], jnp.float32)
    opt = optax.adam(0.1)
    state = opt.init(jnp.zeros(3))
    raw, _ = opt.update(g, state)
    np.testing.assert_array_equal(raw, 0.0)  # the stall
    step, _ = opt.update(tame(g), state)
    np.testing.assert_allclose(step, [-0.1, 0.1, 0.0], rtol=1e-5)
    np.testing.assert_array_equal(tame(jnp.array([3.0, -2.0e5])), [3.0, -2.0e5])


def test_gradient_through_the_slow_updates_matches_finite_differences():
    config = ex.get_config("pendulum-friction", WITH_UPDATES)
    params = ["controller.lam", "law.P", "update.learning_rate"]
    # 50 Adam steps per update make the metric rough at the 1e-3 scale of log(value): so
    # small steps, along each field (not along random mixtures whose slope may be tiny),
    # and the central differences at two steps, whose spread is the reference's own
    # uncertainty (along P it is several per cent, and its float32 rounding differs
    # between CPUs): autodiff lies within that spread, widened by 1 % (10 % for the
    # learning rate, whose slope of about 0.017 is at the float32 noise floor)
    value, grad, checks, _ = _check(config, params, step=(5e-5, 2e-4), directions=np.eye(3))
    for i, widen in enumerate((1e-2, 1e-2, 0.1)):
        fds = [c["directions"][i]["finite_difference"] for c in checks]
        ad = checks[0]["directions"][i]["autodiff"]
        lo, hi = min(fds) - widen * max(map(abs, fds)), max(fds) + widen * max(map(abs, fds))
        assert lo <= ad <= hi, (params[i], ad, fds)
    # the learning rate acts only through the updates' Adam steps: its gradient is not 0
    # (it is exactly 0 when every update is rejected)
    assert grad[-1] != 0


def test_reverse_mode_gives_the_forward_mode_gradient(fast_loop):
    """Reverse mode runs without MuJoCo's constraint rows (the joint limit is never
    reached here), each tick under ``jax.checkpoint``: the same gradient (the forward
    mode's is the finite-difference test's, the same program)."""
    config, (v_f, g_f, _, _) = fast_loop
    v_r, g_r, _, _ = _check(config, FAST_PARAMS, "reverse", n=0)
    assert v_r == pytest.approx(v_f, rel=1e-5)
    np.testing.assert_allclose(g_r, g_f, rtol=1e-3)


def _tune_argv(out, iterations):
    """The command tests' tuning run: the same fields, trajectories and horizon in each,
    so that its full-horizon gradient step and its held-out evaluation are the same
    programs (compiled once: the persistent cache)."""
    argv = ["tune", "--scenario", "pendulum-friction", "--params", "lam", "ks", "--out", str(out)]
    argv += ["--iterations", str(iterations), "--train", "2", "--heldout", "2", "--grad-check", "1"]
    return argv + [a for k, v in {**BASE, "duration_s": 2.0}.items() for a in ("--set", f"{k}={v}")]


def test_tune_command_writes_its_files_and_its_gains_run(tmp_path, capsys):
    out = tmp_path / "tune"
    argv = _tune_argv(out, iterations=3)
    assert cli_main(argv) == 0
    report = json.loads((out / "report.json").read_text())
    for key in ("params", "initial", "final", "loss", "train", "heldout", "grad_check", "wall_s"):
        assert key in report, key
    assert report["params"] == ["controller.lam", "controller.ks"]
    assert len(report["loss"]) == 3 and report["heldout"]["n_trajectories"] == 2
    assert report["grad_check"]["n_checked"] == 1
    # the best iterate is kept: its training loss is the lowest evaluated
    assert report["train"]["final"] <= report["train"]["initial"] + 1e-6
    assert (out / "loss.png").stat().st_size > 0 and not (out / "progress.json").exists()
    err = capsys.readouterr().err
    assert "iteration 3/3" in err and "gradient check" in err
    tuned = json.loads((out / "tuned.json").read_text())
    assert set(tuned) == {"controller.lam", "controller.ks"}
    # nacjax experiment --gains takes them (--fields: the config it would run)
    assert (
        cli_main(
            ["experiment", "pendulum-friction", "--gains", str(out / "tuned.json"), "--fields"]
        )
        == 0
    )
    printed = capsys.readouterr().out
    lam = f"controller.lam = ({tuned['controller.lam'][0]!r},)"
    assert lam in printed, printed
    # a finished run is not replaced
    assert cli_main(argv) == 2
    assert "--force" in capsys.readouterr().err


def test_a_failed_full_horizon_check_truncates_by_itself_and_says_so(tmp_path, capsys, monkeypatch):
    """Without ``--truncate-s``, a gradient that fails its check (here: every check
    fails, the threshold below any error) makes the run truncate at the fallback window,
    said in the output and kept in the report."""
    import importlib

    tune_module = importlib.import_module("nacjax.tuning.tune")

    monkeypatch.setattr(tune_module, "GRAD_CHECK_WARNING", -1.0)
    out = tmp_path / "tune"
    argv = _tune_argv(out, iterations=1)
    assert cli_main(argv) == 0
    report = json.loads((out / "report.json").read_text())
    window = tune_module.FALLBACK_TRUNCATE_S
    assert report["tune"]["truncate_s"] == window
    assert report["grad_check"]["truncated_s"] == window
    assert f"truncated every {window:g} s" in report["warnings"][0]
    assert f"truncated every {window:g} s" in capsys.readouterr().err


@pytest.mark.parametrize(
    "params,match",
    [
        (["bogus"], "unknown field"),
        (["duration_s"], "cannot be tuned by gradient"),
        (["lam", "controller.lam"], "named twice"),
    ],
)
def test_what_cannot_be_tuned_is_one_message(params, match, tmp_path, capsys):
    argv = ["tune", "--scenario", "pendulum-friction", "--out", str(tmp_path / "o"), "--params"]
    assert cli_main([*argv, *params]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
