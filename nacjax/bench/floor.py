"""The floor of the closed loop: XLA's cost analysis of one env-step (FLOP and bytes)
against measured ceilings of the device (a large matmul, a copy)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from nacjax.bench.timing import timed
from nacjax.bench.workloads import n_updates, random_full_buffer, workload_config
from nacjax.scenario import program
from nacjax.scenario.program import batch_inputs


def _cost(fn, *args):
    """``(flops, bytes)`` of one call from XLA's cost analysis (a loop body counts once)."""
    c = jax.jit(fn).lower(*args).compile().cost_analysis()
    c = c[0] if isinstance(c, list) else c
    return float(c.get("flops", float("nan"))), float(c.get("bytes accessed", float("nan")))


def _update_cost(cfg, net, params) -> tuple[float, float]:
    """``(flops, bytes)`` of one slow update: the loop-free part (the buffer fits before
    and after, the spline) plus ``steps`` times one gradient of the batch loss (the
    steps are a loop body, which the cost analysis would count once; costing the update
    with 1 step minus 0 steps would also count the extra buffer fit once per step)."""
    from nacjax.loops.slow_update import slow_update

    slow_cfg = cfg.slow()
    gains = cfg.slow_schedule().update
    n = net.config.n_joints
    buf = random_full_buffer(slow_cfg.buffer_capacity, n)
    no_steps = dataclasses.replace(slow_cfg.update, steps=0)
    key = jax.random.PRNGKey(0)
    f0, b0 = _cost(
        lambda r, a, b: slow_update(net, no_steps, r, a, b, 0.01, key, gains),
        params.regressor,
        params.a,
        buf,
    )
    x = jnp.zeros((slow_cfg.update.batch_size, 4, n))
    y = jnp.zeros((slow_cfg.update.batch_size, n))
    stats = params.regressor["stats"]

    def loss(w, a, x, y):
        p = {"weights": w, "stats": stats}
        pred = jax.vmap(lambda xi: net.sample_regressor(p, xi[1], xi[0], xi[3]) @ a)(x)
        return jnp.mean(jnp.square(pred - y))

    fs, bs = _cost(jax.grad(loss), params.regressor["weights"], params.a, x, y)
    return f0 + slow_cfg.update.steps * fs, b0 + slow_cfg.update.steps * bs


def floor_row() -> dict:
    """FLOPs and bytes of one Baxter env-step from XLA's cost analysis: one ``mjx.step``
    plus one controller step (network, adaptation, saturation) spread over the tick's
    physics substeps, plus the workload's slow updates spread over its env-steps."""
    from nacjax._mjx import mjx
    from nacjax.plants import reset

    cfg = workload_config("adaptive", {"run.physics": "mjx"})  # the cost of MJX's step
    plant, controller, _ = program(cfg, log="blocks")
    inputs, _ = batch_inputs([cfg])
    one = jax.tree_util.tree_map(lambda x: x[0], inputs)
    data = reset(plant, one.q0).data
    ctrl_state = controller.init(one.net.a, one.q0)
    ref = one.reference(jnp.float32(0.0))

    f_phys, b_phys = _cost(lambda d: mjx.step(plant.model, d), data)
    f_ctrl, b_ctrl = _cost(
        lambda st, q, qd: controller.step(one.gains, one.net.regressor, st, q, qd, ref, True)[0],
        ctrl_state,
        one.q0,
        jnp.zeros_like(one.q0),
    )
    learn = workload_config("learning")
    net, params = learn.network_and_params()
    f_upd, b_upd = _update_cost(learn, net, params)
    n = plant.n_substeps
    env_steps = learn.n_ticks * n
    k = n_updates(learn)
    fast_f, fast_b = f_phys + f_ctrl / n, b_phys + b_ctrl / n
    upd_f, upd_b = k * f_upd / env_steps, k * b_upd / env_steps
    return {
        "flops_per_env_step": fast_f + upd_f,
        "bytes_per_env_step": fast_b + upd_b,
        "fast_loop_flops_per_env_step": fast_f,
        "fast_loop_bytes_per_env_step": fast_b,
        "update_flops_per_env_step": upd_f,
        "update_bytes_per_env_step": upd_b,
        "physics_flops": f_phys,
        "controller_flops_per_tick": f_ctrl,
        "flops_per_update": f_upd,
        "n_updates": k,
        "note": "one mjx.step + one controller step / substeps + the workload's slow "
        "updates / its env-steps (XLA cost analysis of one rollout; an update counted as its "
        "loop-free part plus steps x one Adam step); bytes are XLA's bytes accessed, an "
        "upper bound on the traffic a fused batch needs",
    }


def ceilings() -> dict:
    """Measured ceilings: a large float32 matmul (FLOP/s) and a copy (bytes/s)."""
    n = 4096 if jax.devices()[0].platform != "cpu" else 1024
    a = jnp.ones((n, n), jnp.float32)
    mm = jax.jit(lambda x: x @ x)
    _, r, _, _ = timed(mm, a, repeats=5)
    big = jnp.ones((64 * 2**20,), jnp.float32)
    cp = jax.jit(lambda x: x * 1.0001)
    _, rc, _, _ = timed(cp, big, repeats=5)
    return {"matmul_flops_per_s": 2 * n**3 / r, "copy_bytes_per_s": 2 * big.size * 4 / rc}
