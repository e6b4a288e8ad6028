"""``nacjax demo``: what the library does today, in a minute on a laptop CPU.

1. The pendulum under the neural adaptive controller with its true regressor and
   a wrong initial ``â``: the Lyapunov function decreases and the error goes to
   zero once adaptation is on; without adaptation it does not.
2. Baxter's left arm under the PD baseline tracking a slow multi-joint sinusoid.

Writes ``metrics.json``, ``pendulum.png`` and ``baxter_pd.png`` under ``--out``.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, controllers, loops, networks, plants, references, runs
from nacjax.adaptation import adaptation_gains
from nacjax.metrics import per_joint_norms
from nacjax.plotting import error_figure


def pendulum_demo(seconds: float = 20.0):
    plant = plants.pendulum()
    inertia = 0.5**2 / 12 + 0.25**2
    net, params = networks.pendulum_true_regressor(inertia, 1.0, 0.25, 50.0)
    ctrl = controllers.make_controller(net, switching="saturation", dt=plant.control_dt)
    gains = controllers.Gains(
        pd=controllers.pd_gains(1),
        adaptive=controllers.adaptive_gains(1, lam=5.0, ks=0.05, k=0.0),
        adaptation=adaptation_gains(P=0.2),
    )
    wrong = params.replace(a=params.a * jnp.array([1.5, 0.5, 1.0, 0.0]))
    base = loops.make_inputs(
        plant,
        references.sinusoids([0.5], [0.3]),
        gains,
        net=wrong,
        q0=jnp.zeros(1),
        a_true=params.a,
    )
    both = jax.tree_util.tree_map(
        lambda a, b: jnp.stack([a, b]), base, base.replace(adapt_on_time=jnp.float32(1e9))
    )
    n_ticks = round(seconds / plant.control_dt)
    run = _xla.jit(
        jax.vmap(loops.make_rollout(plant, ctrl, loops.LoopConfig(n_ticks=n_ticks, lyapunov=True)))
    )
    _, log = run(both)
    return plant, log


def baxter_pd_demo(seconds: float = 10.0):
    plant = plants.baxter()
    ctrl = controllers.make_controller(
        None, kind="pd", limits=controllers.limits_from_plant(plant), dt=plant.control_dt
    )
    ref = references.random_sinusoids(0, plant.joint_range, freq_range=(0.1, 0.2), fill=0.3)
    inputs = loops.make_inputs(
        plant, ref, controllers.default_gains(7).replace(pd=controllers.pd_gains(7, 0.2, 0.0))
    )
    run = _xla.jit(
        loops.make_rollout(plant, ctrl, loops.LoopConfig(n_ticks=round(seconds / plant.control_dt)))
    )
    _, log = run(inputs)
    return plant, log


def run_demo(out: Path, force: bool = False, progress: bool = True) -> dict:
    """Both demos; figures and ``metrics.json`` in ``out`` (a finished demo there only
    with ``force``)."""
    run = runs.start(
        out, {"demo": 1}, what="demo", finished="metrics.json", force=force, progress=progress
    )
    out, say = run.out, run.say
    say("pendulum: the adaptive controller with the true regressor (compiling) …")
    p_plant, p_log = pendulum_demo()
    V = np.asarray(p_log.V)
    e = np.asarray(p_log.e)
    t = np.asarray(p_log.t[0])
    error_figure(
        out / "pendulum.png",
        t,
        {"adaptation on": e[0], "adaptation off": e[1]},
        ["hinge"],
        "Pendulum, true regressor, wrong initial a: tracking error",
    )
    say("Baxter: PD tracking (compiling) …")
    b_plant, b_log = baxter_pd_demo()
    be = np.asarray(b_log.e)
    error_figure(
        out / "baxter_pd.png",
        np.asarray(b_log.t),
        {"PD (K1 = 0.2)": be},
        list(b_plant.joint_names),
        "Baxter left arm, PD baseline: tracking error",
    )
    metrics = {
        "pendulum": {
            "V_start": float(V[0, 0]),
            "V_end": float(V[0, -1]),
            "max_V_increase_per_tick": float(np.max(np.diff(V[0]))),
            "abs_error_last_5s": {
                "adaptation_on": float(np.abs(e[0, -500:]).max()),
                "adaptation_off": float(np.abs(e[1, -500:]).max()),
            },
        },
        "baxter_pd": {"joints": list(b_plant.joint_names), **per_joint_norms(be)},
    }
    return run.finish("metrics.json", metrics)
