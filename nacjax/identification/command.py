"""``nacjax identify``: the Levenberg–Marquardt fit of :mod:`~nacjax.identification.fit`
run on a log, with its output folder (``identified.json``, ``report.json``, ``fit.png``)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, plants, runs
from nacjax.identification import params as P
from nacjax.identification.fit import IdentifyConfig, evaluate, lm_init, lm_step, problem, segments
from nacjax.identification.log import LogError, PlantLog, check_against

# the fit ends when this many steps in a row do not lower the loss (each raises the damping 4x)
STOP_AFTER_REFUSED = 4


def plant_for_log(log: PlantLog, plant: str | None = None, model=None) -> plants.Plant:
    """The shipped ``plant`` (by name, :data:`nacjax.plants.PLANTS`) or the
    MJCF ``model``, at the log's period."""
    from nacjax.plants import PLANTS

    if (plant is None) == (model is None):
        raise ValueError("give exactly one of --plant or --model")
    try:
        if model is not None:
            p = plants.load_plant(model, control_dt=log.dt)
        elif plant in PLANTS:
            p = PLANTS[plant](log.dt)
        else:
            raise ValueError(f"plant must be one of {tuple(PLANTS)}, got {plant!r}")
    except plants.ModelError as err:
        if "whole multiple" in str(err):
            raise LogError(
                f"the log's period {log.dt:g} s (from t) is not a whole multiple of the "
                f"model's timestep: {err}"
            ) from None
        raise
    check_against(log, p)
    return p


def _iterate(pr, segs, st, config: IdentifyConfig, run: runs.Run):
    """LM steps until ``config.iterations`` or :data:`STOP_AFTER_REFUSED` refusals in a row."""
    step = _xla.jit(lambda st, s: lm_step(pr, s, st))
    losses, seconds, refused = [float(st.cost)], [], 0
    for it in range(config.iterations):
        t0 = time.perf_counter()
        st = jax.block_until_ready(step(st, segs))
        seconds.append(time.perf_counter() - t0)
        losses.append(float(st.cost))
        run.say(
            f"  iteration {it + 1}/{config.iterations}: loss {losses[-1]:.4g}"
            f"{'' if bool(st.accepted) else ' (step refused, damping raised)'}, "
            f"{seconds[-1]:.1f} s"
        )
        refused = 0 if bool(st.accepted) else refused + 1
        if refused >= STOP_AFTER_REFUSED:
            run.say(f"  converged: {refused} steps in a row do not lower the loss")
            break
    return st, losses, seconds


def identify(
    log: PlantLog,
    plant: plants.Plant,
    names,
    out: str | Path,
    config: IdentifyConfig | None = None,
    progress: bool = True,
    force: bool = False,
    source: str = "",
) -> dict:
    """Fit ``names`` of ``plant`` to ``log``; writes ``out/identified.json``,
    ``out/report.json`` and ``out/fit.png`` (``config``: :class:`IdentifyConfig`'s
    defaults where not given). Returns the report."""
    config = config or IdentifyConfig()
    check_against(log, plant)
    pr = problem(
        plant,
        names,
        velocity_weight=config.velocity_weight,
        has_qd=log.qd is not None,
        free_initial_state=config.free_initial_state,
    )
    length = max(1, round(config.segment_s / log.dt))
    segs = segments(log, length)
    settings = {"log": source, "model": plant.path, "drive": plants.drive_as_dict(plant.drive)}
    run = runs.start(
        out,
        {**settings, "params": list(pr.names), "identify": dataclasses.asdict(config)},
        what="identification",
        finished="report.json",
        force=force,
        progress=progress,
    )
    run.say(
        f"identify {', '.join(pr.names)} on {Path(plant.path).name}: {segs.q0.shape[0]} "
        f"segments of {length} ticks; compiling …"
    )
    sim = _xla.jit(lambda u, dx, s: evaluate(pr, u, dx, s))
    u0, dx0 = jnp.asarray(pr.u0), jnp.zeros((segs.q0.shape[0], 2 * plant.n_joints))
    cost0, sim0 = sim(u0, dx0, segs)
    if not np.isfinite(float(cost0)):
        raise LogError("the plant diverges on this log at the starting values")
    st, losses, seconds = _iterate(pr, segs, lm_init(pr, segs, cost0), config, run)
    _, sim1 = sim(st.u, st.dx, segs)
    report = _report(pr, plant, log, segs, config, (u0, st.u), (sim0, sim1), losses, seconds)
    report["log"]["path"] = source
    _figure(run.out / "fit.png", log, segs, sim0.q, sim1.q, plant.joint_names, report)
    run.write_json("identified.json", report["final"])
    return run.finish("report.json", report)


def _report(pr, plant, log, segs, config, us, sims, losses, seconds) -> dict:
    """What the fit found, how well the segments match before and after, and its cost."""
    rms = [float(np.sqrt(np.mean(np.square(np.asarray(m.q) - np.asarray(segs.q))))) for m in sims]
    n, length = plant.n_joints, int(segs.q.shape[1])
    return {
        "params": list(pr.names),
        "units": {k: P.PARAMS[k].unit for k in pr.names},
        "initial": P.as_json(pr.values(us[0]), n),
        "final": P.as_json(pr.values(us[1]), n),
        "loss": losses,
        "fit": {
            "rms_before": rms[0],
            "rms_after": rms[1],
            "unit": "rad (joint positions over every simulated tick)",
        },
        "segments": {"n": int(segs.q0.shape[0]), "ticks": length, "seconds": length * log.dt},
        "log": {"path": "", "samples": int(log.t.size), "dt": log.dt, "qd": log.qd is not None},
        "model": plant.path,
        "identify": dataclasses.asdict(config),
        "s_per_iteration": float(np.median(seconds[1:] or seconds)),
        "first_iteration_s": seconds[0],
    }


def _figure(path, log, segs, before, after, joints, report) -> Path:
    from nacjax.plotting import identify_figure

    start = np.asarray(segs.start)
    L = before.shape[1]
    t = log.t[start[:, None] + np.arange(1, L + 1)]
    return identify_figure(
        path,
        t.ravel(),
        np.asarray(segs.q).reshape(-1, len(joints)),
        np.asarray(before).reshape(-1, len(joints)),
        np.asarray(after).reshape(-1, len(joints)),
        joints,
        report,
    )
