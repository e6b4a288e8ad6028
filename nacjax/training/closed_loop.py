"""Training the regressor for control: its weights descend on the tracking error of
closed-loop rollouts instead of the command's regression error.

Regression (:mod:`nacjax.training.train`) fits ``θ_m ≈ Y(θ̇, θ, θ̇, θ̈) a`` on recorded
samples, where both velocity slots hold the measured velocity. In the controller the
slots differ (``θ̇_r`` and ``θ̇``), so the network's slopes in the measured states act
as feedback gains that the regression loss never sees. Here the loss is what the
controller is for: from the regression-trained network, Adam (optax) on the regressor's
weights (``a`` and the gains as configured, the adaptation law running) minimises the
mean over an ensemble of short rollouts of the paper's metric (the Frobenius norm of
the tracking error). The ensemble draws, per rollout, a reference (its seed), and a
plant: payload, joint friction, spring stiffness and a reality gap of the link
inertias (:func:`ensemble`), the way adaptive-control-oriented meta-learning trains
features through closed-loop simulations of a model ensemble (Richards, Azizan,
Slotine & Pavone, RSS 2021).

Gradients are reverse mode through MJX (:func:`nacjax.tuning.loss.closed_loop_errors`:
each tick rematerialised, the plant without constraint rows); ``truncate_s`` cuts the
carried state's derivatives every that many seconds. At the start the gradient is
checked against central differences along random directions; where the full horizon's
check fails and no window was given, the run truncates every
:data:`nacjax.tuning.tune.FALLBACK_TRUNCATE_S` and says so. Held-out references and
held-out plant draws (seeds never trained on), run through the plant as configured,
decide which weights are kept and when to stop.

Writes ``OUT/network`` (the best weights so far, a checkpoint any ``--network`` takes),
``OUT/state.npz`` after every iteration (``--resume`` continues from it),
``OUT/report.json`` and ``OUT/loss.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from nacjax import _xla, checkpoint, runs
from nacjax.scenario.common import ConfigError, load_network
from nacjax.scenario.fields import config_dict, paths, with_overrides
from nacjax.scenario.program import batch_inputs
from nacjax.storage import fingerprint, load_npz, save_npz
from nacjax.tuning.loss import closed_loop_errors, differentiable
from nacjax.tuning.tune import FALLBACK_TRUNCATE_S, GRAD_CHECK_WARNING, gradient_check, tame

TRAIN_SEED = 1000  # training rollouts draw seeds from here on
HELDOUT_SEED = 20_000  # held-out ones from here on (never trained on)


LOSSES = ("frobenius", "per-joint")


class ClosedLoopError(ValueError):
    """A closed-loop training run that cannot start or cannot go on."""


@dataclasses.dataclass(frozen=True)
class ClosedLoopConfig:
    """How to train through the closed loop.

    Attributes:
      iterations: gradient steps (at most).
      learning_rate: Adam's step on the regressor's weights.
      n_train: training rollouts (each its own reference and plant draw).
      n_heldout: held-out rollouts (seeds never trained on).
      duration_s: each rollout's length (s).
      truncate_s: the window after which the carried state's derivatives are cut, in
        seconds; 0 means the full horizon (or ``FALLBACK_TRUNCATE_S`` of
        :mod:`nacjax.tuning.tune` where that gradient fails the check).
      eval_every: held-out error every this many iterations.
      patience: stop after this many held-out evaluations without a new best (0: never).
      grad_check: random directions of the finite-difference check at the start.
      fd_step: its step along a unit direction of the weights.
      payload_kg: training payloads ``U(lo, hi)`` (where the scenario has a payload).
      friction_scale: joint friction times ``U(lo, hi)`` from the start.
      stiffness_scale: spring stiffness times ``U(lo, hi)``.
      gap: reality-gap size (link masses, centres of mass, inertias within ``±gap``;
        a draw per rollout seed).
      seed: the training seeds start at :data:`TRAIN_SEED` + ``seed``.
      loss: ``'frobenius'``: the mean over rollouts of the Frobenius norm over all joints
        (a joint may get worse where others gain more); ``'per-joint'``: the mean over
        rollouts and joints of each joint's ℓ2 error relative to the starting network's
        on the same rollout, so every joint counts alike.
    """

    iterations: int = 150
    learning_rate: float = 3e-5
    n_train: int = 32
    n_heldout: int = 16
    duration_s: float = 4.0
    truncate_s: float = 0.0
    eval_every: int = 5
    patience: int = 4
    grad_check: int = 3
    fd_step: float = 1e-3
    payload_kg: tuple[float, float] = (0.0, 1.5)
    friction_scale: tuple[float, float] = (1.0, 2.0)
    stiffness_scale: tuple[float, float] = (0.85, 1.0)
    gap: float = 0.2
    seed: int = 0
    loss: str = "frobenius"

    def __post_init__(self):
        if self.loss not in LOSSES:
            raise ClosedLoopError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        for name in ("iterations", "n_train", "n_heldout", "eval_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ClosedLoopError(f"{name} must be an integer >= 1, got {v!r}")
        for name in ("patience", "grad_check"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ClosedLoopError(f"{name} must be an integer >= 0, got {v!r}")
        if not (self.learning_rate > 0 and self.fd_step > 0 and self.duration_s > 0):
            raise ClosedLoopError("learning_rate, fd_step and duration_s must be > 0")
        if not (self.truncate_s >= 0 and math.isfinite(self.truncate_s)):
            raise ClosedLoopError(f"truncate_s must be >= 0, got {self.truncate_s!r}")
        for name in ("payload_kg", "friction_scale", "stiffness_scale"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi) or (name != "payload_kg" and lo <= 0):
                raise ClosedLoopError(f"{name} must be a range 0 < lo <= hi, got {(lo, hi)}")
        if not (0 <= self.gap < 1):
            raise ClosedLoopError(f"gap must be in [0, 1), got {self.gap}")


def ensemble(config, seeds, cl: ClosedLoopConfig) -> list:
    """``config`` once per seed: the seed draws the reference (``reference.seed``), the
    sensor noise, and the plant: payload (attached at a random time), friction and
    stiffness scales, and the reality gap's draw (``plant.gap_seed``)."""
    known = set(paths(config))
    out = []
    for s in seeds:
        u = np.random.default_rng(int(s)).uniform(0.0, 1.0, 4)
        o = {"run.seed": int(s), "reference.seed": int(s)}
        if "plant.payload_kg" in known:
            lo, hi = cl.payload_kg
            o["plant.payload_kg"] = float(lo + (hi - lo) * u[0])
            o["plant.payload_s"] = float(cl.duration_s * 0.5 * u[1])
        if "plant.friction_scale" in known:
            lo, hi = cl.friction_scale
            o["plant.friction_scale"] = float(lo + (hi - lo) * u[2])
            o["plant.friction_switch_s"] = 0.0
        if "plant.stiffness_scale" in known:
            lo, hi = cl.stiffness_scale
            o["plant.stiffness_scale"] = float(lo + (hi - lo) * u[3])
        if "plant.gap" in known and cl.gap > 0:
            o["plant.gap"] = cl.gap
            o["plant.gap_seed"] = int(s)
        out.append(with_overrides(config, o))
    return out


def _base(config, cl: ClosedLoopConfig):
    """The scenario as trained: MJX physics, ``duration_s``, no slow loop."""
    if config.controller.kind != "adaptive":
        raise ClosedLoopError(f"{config.name}: closed-loop training needs the adaptive controller")
    if config.slow_loop:
        raise ClosedLoopError(
            f"{config.name} learns online (a slow loop): closed-loop training runs the fast "
            "loop alone; take a scenario without online learning (baxter-exp1)"
        )
    if "reference.seed" not in set(paths(config)):
        raise ClosedLoopError(f"{config.name} has no reference.seed to draw references from")
    try:
        config = with_overrides(differentiable(config), {"run.duration_s": cl.duration_s})
    except ConfigError as err:
        raise ClosedLoopError(str(err)) from None
    net, params = load_network(config.controller.network)
    if not hasattr(net, "module"):
        raise ClosedLoopError(
            f"controller.network {config.controller.network!r} is not a trained regressor"
        )
    return config, net, params


def _with_weights(inputs, weights):
    """``inputs`` (a batch) with every rollout's regressor weights set to ``weights``."""
    batch = np.shape(inputs.q0)[0]
    tiled = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), weights)
    regressor = {**inputs.net.regressor, "weights": tiled}
    return inputs.replace(net=inputs.net.replace(regressor=regressor))


class _Problem:
    """The batched training and held-out inputs, the compiled gradient step and the
    held-out error (the plant as configured), over a flat vector of the weights."""

    def __init__(self, config, cl: ClosedLoopConfig, weights, truncate_s: float):
        self.config, self.loss = config, cl.loss
        self.z0, self.unravel = ravel_pytree(weights)
        seeds = range(TRAIN_SEED + cl.seed, TRAIN_SEED + cl.seed + cl.n_train)
        self.train = batch_inputs(ensemble(config, seeds, cl))
        held = range(HELDOUT_SEED + cl.seed, HELDOUT_SEED + cl.seed + cl.n_heldout)
        self.held = batch_inputs(ensemble(config, held, cl))
        _, true_errors = closed_loop_errors(config, "forward")

        def held_out(z, inputs, schedule):
            return true_errors(_with_weights(inputs, self.unravel(z)), schedule)

        self.evaluate = _xla.jit(held_out)
        # per-joint: the held-out rollouts judged as the training ones, each joint
        # relative to the starting weights' error on it
        self.held_scale = (
            None
            if cl.loss == "frobenius"
            else np.maximum(np.asarray(self.evaluate(self.z0, *self.held).per_joint), 1e-6)
        )
        self.truncate(truncate_s)

    def truncate(self, truncate_s: float) -> None:
        """The gradient step with the carried state's derivatives cut every
        ``truncate_s`` (0: never); the held-out program is kept."""
        ticks = round(truncate_s * self.config.run.control_hz)
        if truncate_s and ticks < 1:
            raise ClosedLoopError(f"truncate_s = {truncate_s} s is shorter than one control tick")
        _, grad_errors = closed_loop_errors(self.config, "reverse", ticks)

        def loss(z, scale, inputs, schedule):
            health = grad_errors(_with_weights(inputs, self.unravel(z)), schedule)
            if self.loss == "frobenius":
                return jnp.mean(health.frobenius), health
            return jnp.mean(health.per_joint / scale), health

        step = _xla.jit(jax.value_and_grad(loss, has_aux=True))
        scale = None
        if self.loss == "per-joint":
            # each joint's error on each training rollout with the starting weights,
            # from the same compiled step
            ones = jnp.ones(np.shape(self.train[0].q0))  # (rollouts, joints)
            scale = jnp.maximum(step(self.z0, ones, *self.train)[0][1].per_joint, 1e-6)
        self.step = lambda z, inputs, schedule: step(z, scale, inputs, schedule)
        self.truncate_s = truncate_s

    def value(self, z) -> float:
        return float(self.step(z, *self.train)[0][0])

    def held_out(self, z) -> dict:
        h = self.evaluate(z, *self.held)
        fro = np.asarray(h.frobenius, np.float64)
        per_joint = np.asarray(h.per_joint, np.float64)
        judged = fro if self.held_scale is None else np.mean(per_joint / self.held_scale, axis=1)
        return {
            "mean": float(np.mean(judged)),
            "frobenius": float(np.mean(fro)),
            "per_joint": np.mean(per_joint, axis=0).tolist(),
            "finite": bool(np.all(np.asarray(h.finite))),
        }


def _check(pb: _Problem, cl: ClosedLoopConfig, grad) -> dict:
    return gradient_check(pb.value, pb.z0, grad, cl.grad_check, cl.fd_step, cl.seed)


def train_closed_loop(
    config,
    out: str | Path,
    cl: ClosedLoopConfig = ClosedLoopConfig(),
    progress: bool = True,
    resume: bool = False,
    force: bool = False,
) -> dict:
    """Train the regressor of scenario ``config``'s network through its closed loop;
    writes ``out`` (module docstring). Returns the report."""
    config, net, params = _base(config, cl)
    settings = {
        "scenario": config.name,
        "config": config_dict(config),
        "closed_loop": dataclasses.asdict(cl),
    }
    run = runs.start(
        out,
        settings,
        what="closed-loop training",
        finished="report.json",
        partial=("state.npz", "network"),
        resume=resume,
        force=force,
        progress=progress,
    )
    if resume and (run.out / "report.json").exists():
        run.say(f"{run.out} holds this run finished; nothing left to do")
        return json.loads((run.out / "report.json").read_text())
    run.say(
        f"closed-loop training of {config.controller.network} on {config.name}: "
        f"{cl.n_train} training and {cl.n_heldout} held-out rollouts of {cl.duration_s:g} s; "
        "compiling …"
    )
    t0 = time.perf_counter()
    pb = _Problem(config, cl, params.regressor["weights"], cl.truncate_s)
    (value0, health0), grad0 = pb.step(pb.z0, *pb.train)
    compile_s = time.perf_counter() - t0
    notes = []
    check = None
    if cl.grad_check:
        check = _check(pb, cl, grad0)
        run.say(f"  gradient check: max relative error {check['max_rel_error']:.2e}")
        if check["max_rel_error"] > GRAD_CHECK_WARNING and not cl.truncate_s:
            notes.append(
                f"the full-horizon gradient does not match finite differences (max relative "
                f"error {check['max_rel_error']:.2g}); trained with the derivatives truncated "
                f"every {FALLBACK_TRUNCATE_S:g} s instead"
            )
            run.say(f"  {notes[-1]}")
            pb.truncate(FALLBACK_TRUNCATE_S)
            (value0, health0), grad0 = pb.step(pb.z0, *pb.train)
            check = {**_check(pb, cl, grad0), "truncated_s": FALLBACK_TRUNCATE_S}

    opt = optax.adam(cl.learning_rate)
    tag = fingerprint(settings, np.asarray(pb.z0))
    z, state = pb.z0, opt.init(pb.z0)
    history: list[dict] = []
    first = 0
    saved = load_npz(run.out / "state.npz") if resume else None
    if saved is not None and saved[1].get("fingerprint") == tag:
        arrays, meta = saved
        leaves, treedef = jax.tree_util.tree_flatten((z, state))
        z, state = jax.tree_util.tree_unflatten(
            treedef, [jnp.asarray(arrays[f"leaf_{i:04d}"]) for i in range(len(leaves))]
        )
        first, history = int(meta["iterations_done"]), list(meta["history"])
        run.say(f"  resumed after iteration {first}")
    held0 = pb.held_out(pb.z0)
    evals = [h for h in history if "heldout" in h]
    best = min(
        [(held0["mean"], 0)] + [(h["heldout"], h["iteration"]) for h in evals],
        key=lambda x: x[0],
    )
    since_best = sum(1 for h in evals if h["iteration"] > best[1])
    seconds = [h["seconds"] for h in history]
    unit = "rad" if cl.loss == "frobenius" else "(relative to the start)"
    stopped = None
    for it in range(first, cl.iterations):
        if cl.patience and since_best >= cl.patience:
            stopped = it
            run.say(
                f"  stopped after iteration {it}: {cl.patience} held-out evaluations "
                f"without a new best (patience)"
            )
            break
        t = time.perf_counter()
        (value, health), grad = pb.step(z, *pb.train) if it else ((value0, health0), grad0)
        value = float(value)
        finite = bool(np.isfinite(value) and np.all(np.isfinite(np.asarray(grad))))
        if not finite or not bool(np.all(np.asarray(health.finite))):
            raise ClosedLoopError(
                f"iteration {it + 1}: a training rollout or its gradient is not finite; "
                "a smaller learning_rate or a shorter truncate_s may help"
            )
        updates, state = opt.update(tame(grad), state, z)
        z = optax.apply_updates(z, updates)
        entry = {"iteration": it + 1, "train": value, "seconds": time.perf_counter() - t}
        entry["grad_norm"] = float(jnp.linalg.norm(grad))
        if (it + 1) % cl.eval_every == 0 or it + 1 == cl.iterations:
            h = pb.held_out(z)
            entry["heldout"] = h["mean"] if h["finite"] else math.inf
            if entry["heldout"] < best[0]:
                best, since_best = (entry["heldout"], it + 1), 0
                checkpoint.save(
                    run.out / "network",
                    net.config,
                    params.replace(regressor={**params.regressor, "weights": pb.unravel(z)}),
                    config={"closed_loop": dataclasses.asdict(cl), "iteration": it + 1},
                )
            else:
                since_best += 1
        history.append(entry)
        seconds.append(entry["seconds"])
        leaves = jax.tree_util.tree_leaves((z, state))
        save_npz(
            run.out / "state.npz",
            {"fingerprint": tag, "iterations_done": it + 1, "history": history},
            **{f"leaf_{i:04d}": np.asarray(x) for i, x in enumerate(leaves)},
        )
        held = f", held-out {entry['heldout']:.4f}" if "heldout" in entry else ""
        run.say(
            f"  iteration {it + 1}/{cl.iterations}: train {value:.4f} {unit}{held} "
            f"(best {best[0]:.4f} at {best[1]}), {entry['seconds']:.1f} s"
        )
    if best[1] == 0:
        checkpoint.save(
            run.out / "network", net.config, params, config={"closed_loop": "no step kept"}
        )
        notes.append("no iteration lowered the held-out error: the network is the start's")
    report = {
        "scenario": config.name,
        "network_start": config.controller.network,
        "heldout_start": held0["mean"],
        "heldout_unit": unit,
        "heldout_best": best[0],
        "best_iteration": best[1],
        "stopped_after": stopped,
        "heldout_improvement": 1.0 - best[0] / held0["mean"],
        "history": history,
        "grad_check": check,
        "truncate_s": pb.truncate_s,
        "notes": notes,
        "compile_s": compile_s,
        "s_per_iteration": float(np.median(seconds)) if seconds else float("nan"),
        "loss_definition": (
            "mean over rollouts of the Frobenius norm of the tracking error (rad) at the "
            "metric rate over each rollout"
            if cl.loss == "frobenius"
            else "mean over rollouts and joints of each joint's l2 error relative to the "
            "starting network's on that rollout (1: no change)"
        ),
        "closed_loop": dataclasses.asdict(cl),
        "config": config_dict(config),
    }
    from nacjax.plotting import closed_loop_figure

    closed_loop_figure(run.out / "loss.png", report)
    report = run.finish("report.json", report)
    (run.out / "state.npz").unlink(missing_ok=True)
    run.say(
        f"held-out error {held0['mean']:.4f} -> {best[0]:.4f} {unit} "
        f"(iteration {best[1]}); network: {run.out / 'network'}"
    )
    return report
