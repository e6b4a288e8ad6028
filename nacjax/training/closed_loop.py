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

Gradients are reverse mode through MJX (:func:`nacjax.scenario.gradients.closed_loop_errors`:
each tick rematerialised, the plant without constraint rows); ``truncate_s`` cuts the
carried state's derivatives every that many seconds. At the start the gradient is
checked against central differences along random directions; where the full horizon's
check fails and no window was given, the run truncates every
:data:`nacjax.scenario.gradients.FALLBACK_TRUNCATE_S` and says so. Held-out references and
held-out plant draws (seeds never trained on), run through the plant as configured,
decide which weights are kept and when to stop.

Writes ``OUT/network`` (the best weights so far, a checkpoint any ``--network`` takes),
``OUT/state.npz`` after every iteration (``--resume`` continues from it),
``OUT/report.json`` and ``OUT/loss.png``. The settings, the ensemble and the problem
descended on are :mod:`nacjax.training.closed_loop_problem`'s; this module runs it.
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

from nacjax import checkpoint, runs
from nacjax.scenario.fields import config_dict
from nacjax.scenario.gradients import FALLBACK_TRUNCATE_S, GRAD_CHECK_WARNING, tame
from nacjax.storage import fingerprint, load_npz, save_npz
from nacjax.training.closed_loop_problem import (
    HELDOUT_SEED,
    LOSSES,
    TRAIN_SEED,
    ClosedLoopConfig,
    ClosedLoopError,
    Problem,
    ensemble,
    trained_scenario,
)

__all__ = [
    "HELDOUT_SEED",
    "LOSSES",
    "TRAIN_SEED",
    "ClosedLoopConfig",
    "ClosedLoopError",
    "ensemble",
    "train_closed_loop",
]


def train_closed_loop(
    config,
    out: str | Path,
    cl: ClosedLoopConfig | None = None,
    progress: bool = True,
    resume: bool = False,
    force: bool = False,
) -> dict:
    """Train the regressor of scenario ``config``'s network through its closed loop, as
    ``cl`` says (default :class:`ClosedLoopConfig`'s); writes ``out`` (module docstring).
    Returns the report."""
    cl = ClosedLoopConfig() if cl is None else cl
    config, net, params = trained_scenario(config, cl)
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
    start = _start(run, config, cl, params)
    tag = fingerprint(settings, np.asarray(start.problem.z0))
    descent = _descend(run, start, cl, net, params, tag, resume)
    return _finish(run, config, cl, net, params, start, descent)


@dataclasses.dataclass
class _Start:
    """The problem compiled, its first step ``((value, health), grad)`` at the start, the
    gradient check, the notes so far and the seconds the compilation took."""

    problem: Problem
    first_step: tuple
    check: dict | None
    notes: list
    compile_s: float


def _start(run: runs.Run, config, cl: ClosedLoopConfig, params) -> _Start:
    """The problem and its first step; where the full horizon's gradient fails its
    check and no window was given, the problem truncated every
    :data:`~nacjax.scenario.gradients.FALLBACK_TRUNCATE_S` instead (said in a note)."""
    t0 = time.perf_counter()
    pb = Problem(config, cl, params.regressor["weights"], cl.truncate_s)
    first_step = pb.step(pb.z0, *pb.train)
    compile_s = time.perf_counter() - t0
    notes = []
    check = None
    if cl.grad_check:
        check = pb.check(cl, first_step[1])
        run.say(f"  gradient check: max relative error {check['max_rel_error']:.2e}")
        if check["max_rel_error"] > GRAD_CHECK_WARNING and not cl.truncate_s:
            notes.append(
                f"the full-horizon gradient does not match finite differences (max relative "
                f"error {check['max_rel_error']:.2g}); trained with the derivatives truncated "
                f"every {FALLBACK_TRUNCATE_S:g} s instead"
            )
            run.say(f"  {notes[-1]}")
            pb.truncate(FALLBACK_TRUNCATE_S)
            first_step = pb.step(pb.z0, *pb.train)
            check = {**pb.check(cl, first_step[1]), "truncated_s": FALLBACK_TRUNCATE_S}
    return _Start(pb, first_step, check, notes, compile_s)


@dataclasses.dataclass
class _Descent:
    """Where the descent stands: the weights ``z`` and Adam's ``state``, the ``history``
    (an entry per iteration), the held-out error at the start, the ``best`` held-out
    error with its iteration (0: the start), the evaluations since it, and the
    iteration the run stopped after (patience; ``None``: it ran to the end)."""

    z: object
    state: object
    history: list
    held0: dict
    best: tuple
    since_best: int
    stopped: int | None = None


def _unit(cl: ClosedLoopConfig) -> str:
    return "rad" if cl.loss == "frobenius" else "(relative to the start)"


def _resumed(run: runs.Run, tag: str, z, state, resume: bool):
    """``(z, state, iterations done, history)``: the start's, or the saved state's where
    ``resume`` finds one of this run."""
    saved = load_npz(run.out / "state.npz") if resume else None
    if saved is None or saved[1].get("fingerprint") != tag:
        return z, state, 0, []
    arrays, meta = saved
    leaves, treedef = jax.tree_util.tree_flatten((z, state))
    z, state = jax.tree_util.tree_unflatten(
        treedef, [jnp.asarray(arrays[f"leaf_{i:04d}"]) for i in range(len(leaves))]
    )
    first, history = int(meta["iterations_done"]), list(meta["history"])
    run.say(f"  resumed after iteration {first}")
    return z, state, first, history


def _descend(run: runs.Run, start: _Start, cl, net, params, tag: str, resume: bool) -> _Descent:
    """Adam on the weights for ``cl.iterations`` (or until ``cl.patience`` held-out
    evaluations bring no new best); the state saved after every iteration, the best
    weights checkpointed as they come."""
    pb = start.problem
    opt = optax.adam(cl.learning_rate)
    z, state, first, history = _resumed(run, tag, pb.z0, opt.init(pb.z0), resume)
    held0 = pb.held_out(pb.z0)
    evals = [h for h in history if "heldout" in h]
    best = min(
        [(held0["mean"], 0)] + [(h["heldout"], h["iteration"]) for h in evals],
        key=lambda x: x[0],
    )
    since_best = sum(1 for h in evals if h["iteration"] > best[1])
    d = _Descent(z, state, history, held0, best, since_best)
    for it in range(first, cl.iterations):
        if cl.patience and d.since_best >= cl.patience:
            d.stopped = it
            run.say(
                f"  stopped after iteration {it}: {cl.patience} held-out evaluations "
                f"without a new best (patience)"
            )
            break
        entry = _iteration(pb, opt, d, it, start.first_step if not it else None)
        if (it + 1) % cl.eval_every == 0 or it + 1 == cl.iterations:
            _evaluate(run, pb, cl, net, params, d, entry)
        d.history.append(entry)
        leaves = jax.tree_util.tree_leaves((d.z, d.state))
        save_npz(
            run.out / "state.npz",
            {"fingerprint": tag, "iterations_done": it + 1, "history": d.history},
            **{f"leaf_{i:04d}": np.asarray(x) for i, x in enumerate(leaves)},
        )
        held = f", held-out {entry['heldout']:.4f}" if "heldout" in entry else ""
        run.say(
            f"  iteration {it + 1}/{cl.iterations}: train {entry['train']:.4f} {_unit(cl)}"
            f"{held} (best {d.best[0]:.4f} at {d.best[1]}), {entry['seconds']:.1f} s"
        )
    return d


def _iteration(pb: Problem, opt, d: _Descent, it: int, step=None) -> dict:
    """One step of Adam on ``d``'s weights (``step``: the gradient step at them, if
    computed already); returns the iteration's entry."""
    t = time.perf_counter()
    (value, health), grad = pb.step(d.z, *pb.train) if step is None else step
    value = float(value)
    finite = bool(np.isfinite(value) and np.all(np.isfinite(np.asarray(grad))))
    if not finite or not bool(np.all(np.asarray(health.finite))):
        raise ClosedLoopError(
            f"iteration {it + 1}: a training rollout or its gradient is not finite; "
            "a smaller learning_rate or a shorter truncate_s may help"
        )
    updates, d.state = opt.update(tame(grad), d.state, d.z)
    d.z = optax.apply_updates(d.z, updates)
    entry = {"iteration": it + 1, "train": value, "seconds": time.perf_counter() - t}
    entry["grad_norm"] = float(jnp.linalg.norm(grad))
    return entry


def _evaluate(run: runs.Run, pb: Problem, cl, net, params, d: _Descent, entry: dict) -> None:
    """The held-out error of ``d``'s weights into ``entry``; a new best is checkpointed."""
    h = pb.held_out(d.z)
    entry["heldout"] = h["mean"] if h["finite"] else math.inf
    if entry["heldout"] < d.best[0]:
        d.best, d.since_best = (entry["heldout"], entry["iteration"]), 0
        checkpoint.save(
            run.out / "network",
            net.config,
            params.replace(regressor={**params.regressor, "weights": pb.unravel(d.z)}),
            config={"closed_loop": dataclasses.asdict(cl), "iteration": entry["iteration"]},
        )
    else:
        d.since_best += 1


def _finish(run: runs.Run, config, cl, net, params, start: _Start, d: _Descent) -> dict:
    """The start's network where no step was kept; the report, its figure."""
    notes, best, held0, unit = start.notes, d.best, d.held0, _unit(cl)
    if best[1] == 0:
        checkpoint.save(
            run.out / "network", net.config, params, config={"closed_loop": "no step kept"}
        )
        notes.append("no iteration lowered the held-out error: the network is the start's")
    seconds = [h["seconds"] for h in d.history]
    report = {
        "scenario": config.name,
        "network_start": config.controller.network,
        "heldout_start": held0["mean"],
        "heldout_unit": unit,
        "heldout_best": best[0],
        "best_iteration": best[1],
        "stopped_after": d.stopped,
        "heldout_improvement": 1.0 - best[0] / held0["mean"],
        "history": d.history,
        "grad_check": start.check,
        "truncate_s": start.problem.truncate_s,
        "notes": notes,
        "compile_s": start.compile_s,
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
