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
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from nacjax import _xla
from nacjax.experiments.common import ConfigError, write_json
from nacjax.experiments.fields import config_dict, paths, resolve, with_overrides
from nacjax.experiments.program import batch_inputs
from nacjax.storage import claim_output, machine
from nacjax.tuning.loss import MODES, closed_loop_loss, differentiable, value_and_grad
from nacjax.tuning.params import TUNABLE, param_space

HELDOUT_SEED = 10_000  # held-out trajectories use seeds from here on
GRAD_CHECK_WARNING = 0.1  # a larger relative error of the gradient check is reported


class TuneError(ValueError):
    """A tuning run that cannot start or cannot go on."""


@dataclasses.dataclass(frozen=True)
class TuneConfig:
    """How to tune.

    Attributes:
      iterations: gradient steps.
      learning_rate: Adam's step size on ``log(value)`` (0.1: about 10 % per step).
      n_train, n_heldout: trajectories trained on and held out.
      mode: ``'forward'`` or ``'reverse'`` (see :mod:`nacjax.tuning.loss`).
      grad_check: directions of the finite-difference check at the start (0: none).
      fd_step: its step along a unit direction of ``z``.
      payload_spread: training payloads within ``±spread`` of the scenario's mass.
      seed: first training seed is ``seed + 1``; also the check's directions.
      truncate_s: cut the derivatives of the carried state every this many seconds
        (0: the exact gradient). Where the loop chatters on a command limit its
        linearisation grows without bound over a run (``benchmarks/gradient_horizon.py``)
        and the exact gradient is useless; the truncated one counts each window's own
        response. It is then no longer the metric's gradient, so the check against
        finite differences is not expected to agree.
      truncate_law_s: cut the derivatives of ``â`` (and the law's state) every this
        many seconds instead (``None``: with the plant's, every ``truncate_s``; 0: never).
        A window of seconds keeps how ``P`` acts through ``â``; without any cut the
        derivative of ``â`` grows without bound on Baxter
        (``benchmarks/gradient_horizon.py``).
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
    if not config.learning and any(p.startswith("update.") for p in out):
        raise TuneError(f"{config.name} has no slow update: update.* cannot be tuned")
    return out


def trajectories(config, seeds, payload_spread: float = 0.5) -> list:
    """``config`` once per seed: the seed drives the sensor noise, the reference (its
    seed where it has one, else its amplitude and frequency within ±30 % and ±20 %)
    and the payload mass (within ``±payload_spread`` where the scenario has one)."""
    known = set(paths(config))
    out = []
    for s in seeds:
        u = np.random.default_rng(int(s)).uniform(-1.0, 1.0, 3)
        o = {"run.seed": int(s)}
        if "reference.seed" in known:
            o["reference.seed"] = int(s)
        elif {"reference.amplitude", "reference.frequency_hz"} <= known:
            o["reference.amplitude"] = float(config.reference.amplitude * (1.0 + 0.3 * u[0]))
            o["reference.frequency_hz"] = float(config.reference.frequency_hz * (1 + 0.2 * u[1]))
        if "plant.payload_kg" in known and config.plant.payload_kg > 0:
            o["plant.payload_kg"] = float(config.plant.payload_kg * (1.0 + payload_spread * u[2]))
        out.append(with_overrides(config, o))
    return out


def _healthy(value, health, grad, bound) -> bool:
    return bool(
        np.isfinite(value)
        and np.all(np.isfinite(np.asarray(grad)))
        and np.all(np.asarray(health.finite))
        and np.all(np.asarray(health.max_abs_error) <= bound)
    )


GRAD_CAP = 1e6


def tame(grad):
    """``grad`` scaled down, if need be, so that no component exceeds :data:`GRAD_CAP`:
    the same direction, and Adam's second moment (``grad²``) stays finite in float32.
    A gradient of 1e20 (an exploding tangent) would otherwise make that moment
    infinite and every later step zero, the run stalled without a word."""
    g = jnp.asarray(grad)
    return g / jnp.maximum(1.0, jnp.max(jnp.abs(g)) / GRAD_CAP)


def gradient_check(value, z, grad, n: int, step: float, seed: int, directions=None) -> dict:
    """``grad · v`` against central differences of ``value(z) -> float`` along ``n``
    random unit directions ``v`` of ``z`` (or the rows of ``directions``)."""
    rng = np.random.default_rng(seed)
    if directions is None:
        directions = rng.standard_normal((n, np.size(z)))
    rows = []
    for v in np.asarray(directions, dtype=np.float32):
        v = v / np.linalg.norm(v)
        fd = (float(value(z + step * v)) - float(value(z - step * v))) / (2 * step)
        rows.append({"autodiff": float(np.dot(np.asarray(grad), v)), "finite_difference": fd})
    rel = [
        abs(r["autodiff"] - r["finite_difference"])
        / max(abs(r["finite_difference"]), abs(r["autodiff"]), 1e-12)
        for r in rows
    ]
    return {
        "max_rel_error": max(rel) if rel else float("nan"),
        "n_checked": len(rows),
        "step": step,
        "directions": rows,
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
    t_start = time.perf_counter()
    config = differentiable(config)
    paths_ = resolve_params(config, params)
    config.preflight()
    out = Path(out)
    claim_output(
        out,
        {
            "scenario": config.name,
            "config": config_dict(config),
            "params": paths_,
            "tune": dataclasses.asdict(tc),
        },
        finished="report.json",
        what="tuning run",
        force=force,
    )
    train = trajectories(config, range(tc.seed + 1, tc.seed + 1 + tc.n_train), tc.payload_spread)
    held = trajectories(config, range(HELDOUT_SEED, HELDOUT_SEED + tc.n_heldout), tc.payload_spread)
    tr_in, tr_sched = batch_inputs(train)
    ho_in, ho_sched = batch_inputs(held)
    one = jax.tree_util.tree_map(lambda x: x[0], (tr_in, tr_sched))
    space = param_space(paths_, *one, bounds)
    z0 = space.read(*one)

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
    step_fn = _xla.jit(value_and_grad(loss, tc.mode))
    bound = config.run.divergence_bound

    def say(msg):
        if progress:
            print(msg, file=sys.stderr, flush=True)

    say(
        f"tune {config.name}: {space.size} numbers ({', '.join(paths_)}), {tc.mode} mode, "
        f"{tc.n_train} training trajectories; compiling …"
    )
    opt = optax.inject_hyperparams(optax.adam)(learning_rate=tc.learning_rate)
    z, state = z0, opt.init(z0)
    prev = (z, state)
    losses, rejected, seconds, warnings, grad_norms = [], [], [], [], []
    best = (math.inf, z0)
    grad_check = None
    for it in range(tc.iterations):
        t0 = time.perf_counter()
        (value, health), grad = step_fn(z, tr_in, tr_sched)
        value = float(value)
        seconds.append(time.perf_counter() - t0)
        if not _healthy(value, health, grad, bound):
            if it == 0:
                raise TuneError(f"{config.name} diverges (or is not finite) at the starting values")
            rejected.append(it)
            z, state = prev
            state.hyperparams["learning_rate"] = state.hyperparams["learning_rate"] * 0.5
            losses.append(None)
            say(
                f"  iteration {it + 1}/{tc.iterations}: a rollout diverged; step taken back, step size halved"
            )
            continue
        if it == 0 and tc.grad_check:
            # the values come from the compiled gradient program: nothing more compiles
            grad_check = gradient_check(
                lambda x: step_fn(x, tr_in, tr_sched)[0][0],
                z,
                grad,
                tc.grad_check,
                tc.fd_step,
                tc.seed,
            )
            say(
                f"  gradient check: max relative error {grad_check['max_rel_error']:.2e} "
                f"over {tc.grad_check} directions"
            )
            if truncate:
                grad_check["truncated_s"] = tc.truncate_s
                grad_check["truncated_law_s"] = tc.truncate_law_s
            elif not grad_check["max_rel_error"] <= GRAD_CHECK_WARNING:
                warnings.append(
                    f"the gradient does not match finite differences (max relative error "
                    f"{grad_check['max_rel_error']:.2g} at step {tc.fd_step:g}): the metric is "
                    "not smooth at that scale, or the gradient explodes over this horizon (a "
                    "loop chattering on a command limit): --truncate-s 0.1 cuts it per "
                    "window; a shorter run.duration_s or fewer fields may help"
                )
                say(f"  warning: {warnings[-1]}")
        losses.append(value)
        if value < best[0]:
            best = (value, z)
        norm = float(np.linalg.norm(np.asarray(grad, np.float64)))
        grad_norms.append(norm)
        say(
            f"  iteration {it + 1}/{tc.iterations}: loss {value:.4f} rad (train mean Frobenius), "
            f"|grad| {norm:.3g}, {seconds[-1]:.1f} s"
        )
        write_json(
            out / "progress.json",
            {"iteration": it + 1, "loss": losses, "best": space.values(best[1])},
        )
        prev = (z, state)
        updates, state = opt.update(tame(grad), state, z)
        z = space.clip(optax.apply_updates(z, updates))
    z_best = best[1]
    train_i, train_f = (
        float(evaluate(z0, tr_in, tr_sched)),
        float(evaluate(z_best, tr_in, tr_sched)),
    )
    held_i, held_f = float(evaluate(z0, ho_in, ho_sched)), float(evaluate(z_best, ho_in, ho_sched))
    run_s = seconds[1:] or seconds
    report = {
        "scenario": config.name,
        "params": paths_,
        "initial": space.values(z0),
        "final": space.values(z_best),
        "loss": losses,
        "rejected_iterations": rejected,
        "grad_norm": grad_norms,
        "train": {"initial": train_i, "final": train_f, "n_trajectories": tc.n_train},
        "heldout": {"initial": held_i, "final": held_f, "n_trajectories": tc.n_heldout},
        "heldout_improvement": held_i / held_f if held_f > 0 else float("nan"),
        "grad_check": grad_check,
        "warnings": warnings,
        "mode": tc.mode,
        "s_per_iteration": float(np.median(run_s)),
        "first_iteration_s": seconds[0],
        "wall_s": time.perf_counter() - t_start,
        "loss_definition": "mean over trajectories of the Frobenius norm of the tracking "
        "error (rad) at the metric rate over the whole run",
        "tune": dataclasses.asdict(tc),
        "bounds": {
            p: [lo, hi] for p, lo, hi in zip(space.paths, space.lower, space.upper, strict=True)
        },
        "config": config_dict(config),
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d"),
    }
    write_json(out / "tuned.json", space.values(z_best))
    from nacjax.plotting import tune_figure

    tune_figure(out / "loss.png", report)
    write_json(out / "report.json", report)
    (out / "progress.json").unlink(missing_ok=True)
    say(f"held-out error {held_i:.4f} -> {held_f:.4f} rad ({held_i / held_f:.2f}x lower)")
    return report
