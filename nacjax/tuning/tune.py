"""``nacjax tune``: gains by gradient descent through the closed loop.

Adam (optax) on ``z = log(values)`` of the fields named, minimising the mean over a
batch of training trajectories (reference seeds, sensor-noise seeds, payloads where
the scenario has one) of the paper's metric; bounds by clipping ``z``; a step that
makes any training rollout diverge is taken back and the step size halved. At the
start the gradient is checked against central finite differences along a few random
directions; at the start and the end the error is measured on held-out trajectories
(seeds never trained on).

Writes ``OUT/tuned.json`` (field path -> value; ``nacjax experiment NAME --gains
OUT/tuned.json`` runs with it), ``OUT/report.json``, ``OUT/loss.png``, and after
every iteration ``OUT/progress.json`` (the best values so far).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from nacjax import _xla, runs
from nacjax.scenario import randomize
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import config_dict, paths, resolve, with_overrides
from nacjax.scenario.gradients import (  # noqa: F401  (tame: the tuning's name, kept here)
    FALLBACK_TRUNCATE_S,
    GRAD_CHECK_WARNING,
    gradient_check,
    tame,
)
from nacjax.scenario.program import batch_inputs
from nacjax.tuning.loss import MODES, closed_loop_loss, differentiable, value_and_grad
from nacjax.tuning.params import TUNABLE, param_space

HELDOUT_SEED = 10_000  # held-out trajectories use seeds from here on


class TuneError(ValueError):
    """A tuning run that cannot start or cannot go on."""


@dataclasses.dataclass(frozen=True)
class TuneConfig:
    """How to tune.

    Attributes:
      iterations: gradient steps.
      learning_rate: Adam's step size on ``log(value)`` (0.1: about 10 % per step).
      n_train: training trajectories.
      n_heldout: held-out trajectories (seeds never trained on).
      mode: differentiation mode (see :mod:`nacjax.tuning.loss`).
      grad_check: directions of the finite-difference check at the start (0: none).
      fd_step: its step along a unit direction of ``z``.
      payload_spread: training payloads within ``±spread`` of the scenario's mass.
      seed: first training seed is ``seed + 1``; also the check's directions.
      truncate_s: cut the derivatives of the carried state every this many seconds (0:
        the exact gradient, or every :data:`FALLBACK_TRUNCATE_S` where that fails its
        check). Where the loop chatters on a command limit its linearisation grows
        without bound (``docs/tuning.md``); the truncated gradient counts each window's
        own response, and is no longer the metric's (the check need not agree).
      truncate_law_s: cut the derivatives of ``â`` (and the law's state) every this many
        seconds instead (``None``: every ``truncate_s``; 0: never); a window of seconds
        keeps how ``P`` acts through ``â`` (``docs/tuning.md``).
    """

    iterations: int = 20
    learning_rate: float = 0.1
    n_train: int = 4
    n_heldout: int = 4
    mode: str = "forward"
    grad_check: int = 3
    fd_step: float = 1e-2
    payload_spread: float = 0.5
    seed: int = 0
    truncate_s: float = 0.0
    truncate_law_s: float | None = None

    def __post_init__(self):
        for name in ("iterations", "n_train", "n_heldout"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise TuneError(f"{name} must be an integer >= 1, got {v!r}")
        if not (isinstance(self.grad_check, int) and self.grad_check >= 0):
            raise TuneError(f"grad_check must be an integer >= 0, got {self.grad_check!r}")
        if not self.learning_rate > 0 or not self.fd_step > 0:
            raise TuneError("learning_rate and fd_step must be > 0")
        if self.mode not in MODES:
            raise TuneError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not (self.truncate_s >= 0 and math.isfinite(self.truncate_s)):
            raise TuneError(f"truncate_s must be >= 0, got {self.truncate_s!r}")
        law = self.truncate_law_s
        if law is not None and not (law >= 0 and math.isfinite(law)):
            raise TuneError(f"truncate_law_s must be >= 0, got {law!r}")


def resolve_params(config, names) -> list[str]:
    """The config paths of ``names`` (paths or unique field names), each tunable."""
    if not names:
        raise TuneError(f"name at least one field to tune: {', '.join(TUNABLE)}")
    out = []
    for n in names:
        try:
            p = resolve(config, n)
        except ConfigError as err:
            raise TuneError(str(err)) from None
        if p not in TUNABLE:
            raise TuneError(f"{p} cannot be tuned by gradient; tunable: {', '.join(TUNABLE)}")
        if p in out:
            raise TuneError(f"{p} is named twice")
        out.append(p)
    if config.controller.kind == "pd" and any(p.startswith(("law.", "update.")) for p in out):
        raise TuneError("the PD controller has no adaptation law or slow update to tune")
    if not config.slow_loop and any(p.startswith("update.") for p in out):
        raise TuneError(f"{config.name} has no slow update: update.* cannot be tuned")
    return out


def trajectories(config, seeds, payload_spread: float = 0.5) -> list:
    """``config`` once per seed: the seed drives the sensor noise, the reference (its
    seed where it has one, else its amplitude and frequency within ±30 % and ±20 %)
    and the payload mass (within ``±payload_spread`` where the scenario has one;
    :func:`nacjax.scenario.randomize.draw_spread`)."""
    known = set(paths(config))
    return [
        with_overrides(config, randomize.draw_spread(s, config, known, payload_spread))
        for s in seeds
    ]


def _healthy(value, health, grad, bound) -> bool:
    return bool(
        np.isfinite(value)
        and np.all(np.isfinite(np.asarray(grad)))
        and np.all(np.asarray(health.finite))
        and np.all(np.asarray(health.max_abs_error) <= bound)
    )


class _Problem(NamedTuple):
    """What a tuning run descends on: the tuned numbers' space and start, the batched
    training and held-out inputs, the compiled gradient step and true metric."""

    config: object
    paths: list
    space: object
    z0: jnp.ndarray
    train: tuple
    held: tuple
    step: object
    evaluate: object
    truncated: bool


def _problem(config, paths_, tc: TuneConfig, bounds) -> _Problem:
    train = batch_inputs(
        trajectories(config, range(tc.seed + 1, tc.seed + 1 + tc.n_train), tc.payload_spread)
    )
    held = batch_inputs(
        trajectories(config, range(HELDOUT_SEED, HELDOUT_SEED + tc.n_heldout), tc.payload_spread)
    )
    one = jax.tree_util.tree_map(lambda x: x[0], train)
    space = param_space(paths_, *one, bounds)

    def ticks(name):
        seconds = getattr(tc, name)
        if seconds is None:
            return None
        n = round(seconds * config.run.control_hz)
        if seconds and n < 1:
            raise TuneError(f"{name} = {seconds} s is shorter than one control tick")
        return n

    truncate, law = ticks("truncate_s"), ticks("truncate_law_s")
    _, loss = closed_loop_loss(config, space, tc.mode, truncate, law)
    _, true_loss = closed_loop_loss(config, space, "forward")  # the plant as configured
    evaluate = _xla.jit(lambda z, i, s: true_loss(z, i, s)[0])
    step = _xla.jit(value_and_grad(loss, tc.mode))
    return _Problem(
        config, paths_, space, space.read(*one), train, held, step, evaluate, bool(truncate)
    )


def _check_gradient(pb: _Problem, tc: TuneConfig, z, grad) -> tuple[dict, str | None]:
    """The finite-difference check at the start, and the warning it calls for."""
    # the values come from the compiled gradient program: nothing more compiles
    check = gradient_check(
        lambda x: pb.step(x, *pb.train)[0][0], z, grad, tc.grad_check, tc.fd_step, tc.seed
    )
    if pb.truncated:
        return {**check, "truncated_s": tc.truncate_s, "truncated_law_s": tc.truncate_law_s}, None
    if check["max_rel_error"] <= GRAD_CHECK_WARNING:
        return check, None
    return check, (
        f"the gradient does not match finite differences (max relative error "
        f"{check['max_rel_error']:.2g} at step {tc.fd_step:g}): the metric is "
        "not smooth at that scale, or the gradient explodes over this horizon (a "
        "loop chattering on a command limit): --truncate-s 0.1 cuts it per "
        "window; a shorter run.duration_s or fewer fields may help"
    )


def _horizon(pb: _Problem, tc: TuneConfig, bounds, run: runs.Run):
    """``(problem, config, note)``: as given, or truncated every :data:`FALLBACK_TRUNCATE_S`
    where no ``truncate_s`` was given and the full-horizon gradient fails its check."""
    if pb.truncated or not tc.grad_check or FALLBACK_TRUNCATE_S >= pb.config.run.duration_s:
        return pb, tc, None
    check, warning = _check_gradient(pb, tc, pb.z0, pb.step(pb.z0, *pb.train)[1])
    if warning is None:
        return pb, tc, None
    note = (
        f"the full-horizon gradient does not match finite differences (max relative error "
        f"{check['max_rel_error']:.2g}); tuning with the derivatives truncated every "
        f"{FALLBACK_TRUNCATE_S:g} s instead (truncate_s; set it to choose another window)"
    )
    run.say(f"  {note}")
    tc = dataclasses.replace(tc, truncate_s=FALLBACK_TRUNCATE_S)
    return _problem(pb.config, pb.paths, tc, bounds), tc, note


def _descend(pb: _Problem, tc: TuneConfig, run: runs.Run) -> dict:
    """Adam on ``z``; a step that makes a rollout diverge is taken back, its size halved."""
    opt = optax.inject_hyperparams(optax.adam)(learning_rate=tc.learning_rate)
    z, state = pb.z0, opt.init(pb.z0)
    prev, best = (z, state), (math.inf, pb.z0)
    tr = {
        "loss": [],
        "rejected": [],
        "seconds": [],
        "grad_norm": [],
        "grad_check": None,
        "warnings": [],
    }
    for it in range(tc.iterations):
        t0 = time.perf_counter()
        (value, health), grad = pb.step(z, *pb.train)
        value = float(value)
        tr["seconds"].append(time.perf_counter() - t0)
        if not _healthy(value, health, grad, pb.config.run.divergence_bound):
            if it == 0:
                raise TuneError(
                    f"{pb.config.name} diverges (or is not finite) at the starting values"
                )
            tr["rejected"].append(it)
            tr["loss"].append(None)
            z, state = prev
            state.hyperparams["learning_rate"] = state.hyperparams["learning_rate"] * 0.5
            run.say(
                f"  iteration {it + 1}/{tc.iterations}: a rollout diverged; step taken back, step size halved"
            )
            continue
        if it == 0 and tc.grad_check:
            tr["grad_check"], warning = _check_gradient(pb, tc, z, grad)
            run.say(
                f"  gradient check: max relative error {tr['grad_check']['max_rel_error']:.2e} over {tc.grad_check} directions"
            )
            if warning:
                tr["warnings"].append(warning)
                run.say(f"  warning: {warning}")
        tr["loss"].append(value)
        if value < best[0]:
            best = (value, z)
        tr["grad_norm"].append(float(np.linalg.norm(np.asarray(grad, np.float64))))
        run.say(
            f"  iteration {it + 1}/{tc.iterations}: loss {value:.4f} rad (train mean Frobenius), "
            f"|grad| {tr['grad_norm'][-1]:.3g}, {tr['seconds'][-1]:.1f} s"
        )
        run.write_json(
            "progress.json",
            {"iteration": it + 1, "loss": tr["loss"], "best": pb.space.values(best[1])},
        )
        prev = (z, state)
        updates, state = opt.update(tame(grad), state, z)
        z = pb.space.clip(optax.apply_updates(z, updates))
    return {**tr, "z_best": best[1]}


def _report(pb: _Problem, tc: TuneConfig, tr: dict) -> dict:
    z0, z1, space = pb.z0, tr["z_best"], pb.space
    train = [float(pb.evaluate(z, *pb.train)) for z in (z0, z1)]
    held = [float(pb.evaluate(z, *pb.held)) for z in (z0, z1)]
    return {
        "scenario": pb.config.name,
        "params": pb.paths,
        "initial": space.values(z0),
        "final": space.values(z1),
        "loss": tr["loss"],
        "rejected_iterations": tr["rejected"],
        "grad_norm": tr["grad_norm"],
        "train": {"initial": train[0], "final": train[1], "n_trajectories": tc.n_train},
        "heldout": {"initial": held[0], "final": held[1], "n_trajectories": tc.n_heldout},
        "heldout_improvement": held[0] / held[1] if held[1] > 0 else float("nan"),
        "grad_check": tr["grad_check"],
        "warnings": tr["warnings"],
        "mode": tc.mode,
        "s_per_iteration": float(np.median(tr["seconds"][1:] or tr["seconds"])),
        "first_iteration_s": tr["seconds"][0],
        "loss_definition": "mean over trajectories of the Frobenius norm of the tracking "
        "error (rad) at the metric rate over the whole run",
        "tune": dataclasses.asdict(tc),
        "bounds": {
            p: [lo, hi] for p, lo, hi in zip(space.paths, space.lower, space.upper, strict=True)
        },
        "config": config_dict(pb.config),
    }


def tune(
    config,
    params,
    out: str | Path,
    tune_config: TuneConfig = TuneConfig(),
    progress: bool = True,
    force: bool = False,
    bounds: dict | None = None,
) -> dict:
    """Tune ``params`` (field paths or names) of scenario ``config``; writes ``out``.

    Returns the report (also ``out/report.json``)."""
    tc = tune_config
    config = differentiable(config)
    paths_ = resolve_params(config, params)
    config.preflight()
    settings = {"scenario": config.name, "config": config_dict(config), "params": paths_}
    run = runs.start(
        out,
        {**settings, "tune": dataclasses.asdict(tc)},
        what="tuning run",
        finished="report.json",
        force=force,
        progress=progress,
    )
    pb = _problem(config, paths_, tc, bounds)
    run.say(
        f"tune {config.name}: {pb.space.size} numbers ({', '.join(paths_)}), {tc.mode} mode, "
        f"{tc.n_train} training trajectories; compiling …"
    )
    pb, tc, note = _horizon(pb, tc, bounds, run)
    tr = _descend(pb, tc, run)
    if note:
        tr["warnings"].insert(0, note)
    report = _report(pb, tc, tr)
    run.write_json("tuned.json", pb.space.values(tr["z_best"]))
    from nacjax.plotting import tune_figure

    tune_figure(run.out / "loss.png", report)
    report = run.finish("report.json", report)
    (run.out / "progress.json").unlink(missing_ok=True)
    h = report["heldout"]
    run.say(
        f"held-out error {h['initial']:.4f} -> {h['final']:.4f} rad ({h['initial'] / h['final']:.2f}x lower)"
    )
    return report
