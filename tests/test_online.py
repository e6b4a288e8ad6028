"""Online learning: the buffer, the JAX spline, the slow update, the slow loop."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import nacjax
from nacjax import checkpoint, controllers, loops, plants, references
from nacjax.acceleration import spline_acceleration_jax
from nacjax.loops.slow import SlowConfig, make_slow_rollout, slow_schedule


def test_buffer_wraps_around_and_records_only_while_collecting():
    buf = loops.buffer_init(8, 1)
    for v in range(11):
        buf = loops.buffer_push(buf, jnp.full(1, v), jnp.full(1, v), jnp.full(1, v), True)
        buf = loops.buffer_push(buf, jnp.full(1, -1), jnp.full(1, -1), jnp.full(1, -1), False)
    th, q, qd, valid = loops.buffer_ordered(buf)
    np.testing.assert_array_equal(np.asarray(q)[:, 0], np.arange(3, 11))
    assert bool(valid.all()) and int(buf.count) == 11
    part = loops.buffer_init(8, 1)
    for v in range(3):
        part = loops.buffer_push(part, jnp.full(1, v), jnp.full(1, v), jnp.full(1, v), True)
    _, q, _, valid = loops.buffer_ordered(part)
    np.testing.assert_array_equal(np.asarray(valid), [True] * 3 + [False] * 5)
    np.testing.assert_array_equal(np.asarray(q)[:3, 0], [0, 1, 2])


@pytest.mark.parametrize("end", ["natural", "not-a-knot"])
@pytest.mark.parametrize("n_valid", [None, 37])
def test_jax_spline_matches_scipy_for_each_end_condition(end, n_valid):
    """All rows, and the first 37 of 300 (the rest must come out 0), against scipy's
    ``CubicSpline`` with the same end condition through the same samples."""
    dt = 0.01
    t = np.arange(300) * dt
    # offsets: no sample at either end is 0, so each end formula's every term counts
    qd = np.stack(
        [np.sin(2 * np.pi * 0.7 * t) + 0.5, np.cos(2 * np.pi * 1.3 * t) * t - 0.3], axis=1
    )
    ours = np.asarray(
        spline_acceleration_jax(
            jnp.asarray(qd, jnp.float32), dt, None if n_valid is None else jnp.int32(n_valid), end
        )
    )
    m = len(t) if n_valid is None else n_valid
    ref = CubicSpline(t[:m], qd[:m], axis=0, bc_type=end).derivative()(t[:m])
    # float32 right-hand side 3 (y_{i+1} - y_{i-1}) / h: ~1e-5 relative rounding
    np.testing.assert_allclose(ours[:m], ref, atol=2e-3 * np.abs(ref).max())
    np.testing.assert_array_equal(ours[m:], 0.0)
    # the ends differ from the other condition's (the test sees which one ran)
    other = "natural" if end == "not-a-knot" else "not-a-knot"
    ref_other = CubicSpline(t[:m], qd[:m], axis=0, bc_type=other).derivative()(t[:m])
    assert np.abs(ours[0] - ref_other[0]).max() > 10 * np.abs(ours[0] - ref[0]).max()


def test_spline_end_condition_is_checked():
    with pytest.raises(ValueError, match="end condition"):
        spline_acceleration_jax(jnp.zeros((8, 1)), 0.01, end="clamped")


@pytest.mark.parametrize("n_pushed", [40, 100])
def test_buffer_acceleration_is_the_spline_of_the_valid_window(n_pushed):
    """A partly filled (40 of 64) and a wrapped (100 into 64) buffer: the slow update's
    θ̈ on every usable sample is the derivative of the natural spline through the
    written samples alone (scipy), and the usable samples are the window less its
    edges."""
    cap, dt, edge = 64, 0.01, 5
    t = np.arange(n_pushed) * dt
    qd = np.stack([np.sin(2 * np.pi * 0.8 * t) + 0.5, np.cos(2 * np.pi * 1.1 * t) * t], axis=1)
    buf = loops.buffer_init(cap, 2)
    for i in range(n_pushed):
        v = jnp.asarray(qd[i], jnp.float32)
        buf = loops.buffer_push(buf, v, v, v, True)
    x, _, usable = loops.buffer_samples(buf, dt, edge)
    n_valid = min(n_pushed, cap)
    window = qd[n_pushed - n_valid :]
    tw = np.arange(n_valid) * dt
    ref = CubicSpline(tw, window, axis=0, bc_type="natural").derivative()(tw)
    expected_usable = np.zeros(cap, bool)
    expected_usable[edge : n_valid - edge] = True
    np.testing.assert_array_equal(np.asarray(usable), expected_usable)
    ours = np.asarray(x[:, 3])[expected_usable]
    np.testing.assert_allclose(ours, ref[edge : n_valid - edge], atol=2e-3 * np.abs(ref).max())


@pytest.fixture(scope="module")
def pendulum_net():
    return checkpoint.shipped("pendulum")


SECONDS = 4.0  # every closed-loop test here runs 4 s, so they share one compiled program


@pytest.fixture(scope="module")
def pendulum_program(pendulum, pendulum_net):
    """``(controller, loop, jitted learning rollout)``, compiled once for the module."""
    net, _, _ = pendulum_net
    ctrl = controllers.make_controller(net, plant=pendulum, switching="saturation")
    loop = loops.LoopConfig(n_ticks=round(SECONDS / pendulum.control_dt))
    cfg = SlowConfig(
        block_ticks=50,
        buffer_capacity=300,
        update=loops.SlowUpdateConfig(steps=20, batch_size=64, require_improvement=False),
    )
    return ctrl, loop, nacjax.jit(make_slow_rollout(pendulum, ctrl, loop, cfg))


def _pendulum_setup(pendulum, pendulum_net, program, period, first, latency=0.0):
    _, params, _ = pendulum_net
    gains = controllers.default_gains(1, lam=5.0, ks=0.05, k=0.0).replace(
        adaptation=controllers.default_gains(1).adaptation.replace(P=jnp.float32(0.01))
    )
    variation = plants.nominal(
        pendulum,
        friction_before=plants.viscous_coulomb(1, 0.05, 0.05),
        friction_after=plants.stribeck(1, 0.3, 0.3, 0.8, 0.2),
        friction_switch_time=0.5,
    )
    inputs = loops.make_inputs(
        pendulum,
        references.sinusoids([0.6], [0.4]),
        gains,
        variation,
        net=params,
        adapt_on_time=1.0,
        q0=jnp.zeros(1),
    )
    ctrl, loop, run = program
    schedule = slow_schedule(
        collect_on_time=1.0,
        first_update_time=first,
        period=period,
        latency=latency,
        learning_rate=3e-4,
    )
    return ctrl, loop, inputs, run, schedule


def test_learning_run_with_no_update_equals_the_plain_run(pendulum, pendulum_net, pendulum_program):
    """No update due: the weights in use stay the initial ones exactly, and the run is
    the plain run. The two are different XLA programs, whose fusions may round one
    float32 operation differently (1 ulp), so the logs are compared to rounding."""
    ctrl, loop, inputs, run, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, np.inf
    )
    final, log_learn, updates = run(inputs, schedule)
    _, log_plain = nacjax.jit(loops.make_rollout(pendulum, ctrl, loop))(inputs)
    assert not bool(np.asarray(updates.due).any())
    for a, b in zip(
        jax.tree_util.tree_leaves(final.slow.active),
        jax.tree_util.tree_leaves(inputs.net.regressor),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for a, b in zip(
        jax.tree_util.tree_leaves(log_learn), jax.tree_util.tree_leaves(log_plain), strict=True
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)


def test_a_batch_logs_each_rollout_in_its_own_row(pendulum, pendulum_net, pendulum_program):
    """A batch of two different rollouts with no update due, logged per tick: each
    row of the learning run's log is that rollout's plain run (the blocks of the slow
    loop put back in time order per rollout, not interleaved across the batch). On
    the MuJoCo C pendulum, which compiles without MJX."""
    ctrl, loop, inputs, _, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, np.inf
    )
    plant = plants.with_physics(pendulum, "c")
    other = inputs.replace(reference=references.sinusoids([0.3], [0.7]), q0=jnp.full(1, 0.1))
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), inputs, other)
    schedules = jax.tree_util.tree_map(lambda *x: jnp.stack(x), schedule, schedule)
    cfg = SlowConfig(
        block_ticks=50,
        buffer_capacity=300,
        update=loops.SlowUpdateConfig(steps=2, batch_size=16),
    )
    learn = nacjax.jit(make_slow_rollout(plant, ctrl, loop, cfg, batched=True))
    _, log_learn, _ = learn(batch, schedules)
    _, log_plain = nacjax.jit(loops.make_rollout(plant, ctrl, loop, batched=True))(batch)
    assert loop.n_ticks // cfg.block_ticks > 1
    assert np.abs(np.asarray(log_plain.e[0] - log_plain.e[1])).max() > 0.1  # they differ
    for a, b in zip(
        jax.tree_util.tree_leaves(log_learn), jax.tree_util.tree_leaves(log_plain), strict=True
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)


def test_the_update_sees_the_buffer_spacing_of_its_stride(pendulum, pendulum_net):
    """At 200 Hz with a 100 Hz buffer (stride 2) the update is ``slow_update`` called
    by hand on the samples the log shows were recorded, spaced ``2 Δt`` apart (the
    spacing sets the spline's θ̈), with the key of the loop's rule: the same MSE
    before training and the same new weights."""
    from nacjax.loops.buffer import Buffer
    from nacjax.loops.slow_update import slow_update

    net, params, _ = pendulum_net
    plant = plants.with_physics(plants.pendulum(control_dt=0.005), "c")
    ctrl = controllers.make_controller(net, plant=plant, switching="saturation")
    loop = loops.LoopConfig(n_ticks=300)  # 1.5 s, 6 blocks of 50 ticks
    cfg = SlowConfig(
        block_ticks=50,
        buffer_capacity=40,
        buffer_stride=2,
        update=loops.SlowUpdateConfig(steps=5, batch_size=16, require_improvement=False),
    )
    inputs = loops.make_inputs(
        plant, references.sinusoids([0.6], [0.8]), net=params, adapt_on_time=np.inf
    )
    schedule = slow_schedule(
        collect_on_time=0.25, first_update_time=1.0, period=10.0, learning_rate=3e-4
    )
    run = nacjax.jit(make_slow_rollout(plant, ctrl, loop, cfg))
    final, log, updates = run(inputs, schedule)
    (block,) = np.flatnonzero(np.asarray(updates.due))
    end = (block + 1) * cfg.block_ticks  # the update at the end of this block
    ticks = np.arange(50, end, 2)[-cfg.buffer_capacity :]  # recorded from 0.25 s, stride 2
    buf = Buffer(
        theta_m=jnp.asarray(log.theta_m)[ticks],
        q=jnp.asarray(log.q)[ticks],
        qd=jnp.asarray(log.qd)[ticks],
        count=jnp.int32(cfg.buffer_capacity),
    )
    # the update's key: the rollout's key folded with 1, split once per block
    key = jax.random.fold_in(inputs.key, 1)
    for _ in range(block + 1):
        key, k_up = jax.random.split(key)
    gains = schedule.update
    assert float(gains.learning_rate) == pytest.approx(3e-4)
    new, info = slow_update(
        net, cfg.update, params.regressor, params.a, buf, 2 * plant.control_dt, k_up, gains
    )
    _, wrong = slow_update(
        net, cfg.update, params.regressor, params.a, buf, plant.control_dt, k_up, gains
    )
    got = float(np.asarray(updates.mse_before)[block])
    np.testing.assert_allclose(got, float(info.mse_before), rtol=1e-4)
    assert abs(float(wrong.mse_before) - got) > 1e-3 * got  # the spacing shows
    # the weights it wrote: the same minibatches (its key) and Adam steps
    for x, y in zip(
        jax.tree_util.tree_leaves(final.slow.pending),
        jax.tree_util.tree_leaves(new),
        strict=True,
    ):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-4, atol=1e-6)
    moved = jax.tree_util.tree_map(jnp.subtract, new, params.regressor)
    assert max(float(jnp.abs(m).max()) for m in jax.tree_util.tree_leaves(moved)) > 1e-6
    # the rate the schedule carries is the one the loop ran at: by hand at the default
    # rate the weights differ from the loop's
    other, _ = slow_update(
        net,
        cfg.update,
        params.regressor,
        params.a,
        buf,
        2 * plant.control_dt,
        k_up,
        loops.slow_update_gains(),
    )
    assert float(gains.learning_rate) != float(loops.slow_update_gains().learning_rate)
    differs = [
        float(np.abs(np.asarray(x) - np.asarray(y)).max())
        for x, y in zip(
            jax.tree_util.tree_leaves(final.slow.pending),
            jax.tree_util.tree_leaves(other),
            strict=True,
        )
    ]
    assert max(differs) > 1e-5


def test_the_slow_update_rates_have_one_home():
    """The rates live in the traced gains alone: the static config refuses them, so a
    test (or a user) cannot set a rate the loop does not run at."""
    for name in ("learning_rate", "prox", "l2"):
        with pytest.raises(TypeError):
            loops.SlowUpdateConfig(**{name: 1e-4})
        assert name in loops.SlowUpdateGains.__dataclass_fields__


def test_block_log_sums_every_stride_th_tick_of_the_full_log(
    pendulum, pendulum_net, pendulum_program
):
    """The same run logged per tick and per block (metric stride 5): each block's
    ``e_sq`` is the sum of ``e²`` over its ticks ``k`` with ``k % 5 == 0``."""
    ctrl, loop, inputs, run, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, 1.5
    )
    cfg = SlowConfig(
        block_ticks=50,
        buffer_capacity=300,
        update=loops.SlowUpdateConfig(steps=20, batch_size=64, require_improvement=False),
        log="blocks",
        metric_stride=5,
    )
    blocks_run = nacjax.jit(make_slow_rollout(pendulum, ctrl, loop, cfg))
    _, full, _ = run(inputs, schedule)
    _, blocks, _ = blocks_run(inputs, schedule)
    e = np.asarray(full.e, np.float64)
    n_blocks = e.shape[0] // 50
    by_hand = np.stack([np.sum(e[b * 50 : (b + 1) * 50 : 5] ** 2, axis=0) for b in range(n_blocks)])
    np.testing.assert_allclose(np.asarray(blocks.e_sq), by_hand, rtol=1e-4)
    # and each block's ‖â‖ is the one at its last tick
    a_norm = np.asarray(full.a_norm)
    np.testing.assert_allclose(np.asarray(blocks.a_norm), a_norm[49::50], rtol=1e-6)
    assert np.any(a_norm[49::50] != a_norm[48::50])  # â adapts: the tick matters


def test_updates_happen_on_schedule_and_leave_a_untouched(pendulum, pendulum_net, pendulum_program):
    _, _, inputs, run, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, 2.5, latency=0.3
    )
    final, log, updates = run(inputs, schedule)
    due_times = np.asarray(updates.time)[np.asarray(updates.due)]
    np.testing.assert_allclose(due_times, [2.5, 3.5])
    sel = np.asarray(updates.due)
    assert bool(np.asarray(updates.accepted)[sel].all())
    # a block without an update records none: nothing accepted, no samples, no change
    assert not np.asarray(updates.accepted)[~sel].any()
    assert not np.asarray(updates.weight_change)[~sel].any()
    # each update trained on the written samples less 5 at each end: 1.0-2.5 s and
    # 1.0-3.5 s at 100 Hz (a partly filled buffer of 300)
    np.testing.assert_array_equal(np.asarray(updates.samples)[sel], [150 - 10, 250 - 10])
    assert np.all(np.asarray(updates.mse_before)[sel] > 0)
    # the regressor changed, the output layer is the fast law's alone (P = 0.01)
    w0 = jax.tree_util.tree_leaves(inputs.net.regressor["weights"])
    w1 = jax.tree_util.tree_leaves(final.slow.active["weights"])
    assert any(
        not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(w0, w1, strict=True)
    )
    assert np.all(np.isfinite(np.asarray(log.e)))


def test_a_rollout_not_due_records_no_update_when_another_of_the_batch_is(
    pendulum, pendulum_net, pendulum_program
):
    """A batch of two: the first rollout's updates at 2.5 and 3.5 s, the second's never.
    The update is computed for the whole batch at those blocks; the second rollout's
    record holds none (nothing accepted, zeros) and its weights stay the initial ones."""
    ctrl, loop, inputs, _, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, 2.5
    )
    never = schedule.replace(first_update_time=jnp.float32(jnp.inf))
    pair = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), a, b)  # noqa: E731
    cfg = SlowConfig(
        block_ticks=50,
        buffer_capacity=300,
        update=loops.SlowUpdateConfig(steps=20, batch_size=64, require_improvement=False),
    )
    run = nacjax.jit(make_slow_rollout(pendulum, ctrl, loop, cfg, batched=True))
    final, _, updates = run(pair(inputs, inputs), pair(schedule, never))
    due = np.asarray(updates.due)
    assert due[0].sum() == 2 and not due[1].any()
    assert bool(np.asarray(updates.accepted)[0][due[0]].all())
    for field in ("accepted", "mse_before", "mse_after", "samples", "weight_change"):
        assert not np.asarray(getattr(updates, field))[1].any(), field
    for a, b in zip(
        jax.tree_util.tree_leaves(final.slow.active),
        jax.tree_util.tree_leaves(inputs.net.regressor),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(a)[1], np.asarray(b))


def test_updates_in_groups_of_rollouts_are_the_whole_batchs(
    pendulum, pendulum_net, pendulum_program
):
    """``rollouts_at_once``: a batch of three whose updates fall at different blocks
    (2.5 s, 3.0 s, never), its updates computed two rollouts at a time (a group of two,
    then a remainder of one), gives each rollout the weights, records and errors of the
    whole batch computed at once (and the grouped program has the loop over groups)."""
    ctrl, loop, inputs, _, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, 2.5
    )
    later = schedule.replace(first_update_time=jnp.float32(3.0))
    never = schedule.replace(first_update_time=jnp.float32(jnp.inf))
    three = lambda *xs: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *xs)  # noqa: E731
    outs, scans = [], []
    args = (three(inputs, inputs, inputs), three(schedule, later, never))
    for at_once in (0, 2):
        upd = loops.SlowUpdateConfig(
            steps=20, batch_size=64, require_improvement=False, rollouts_at_once=at_once
        )
        cfg = SlowConfig(block_ticks=50, buffer_capacity=300, update=upd)
        run = nacjax.jit(make_slow_rollout(pendulum, ctrl, loop, cfg, batched=True))
        scans.append(str(run.trace(*args).jaxpr).count("scan["))
        outs.append(run(*args))
    (whole, log_w, up_w), (groups, log_g, up_g) = outs
    assert scans[1] > scans[0], scans
    due = np.asarray(up_w.due)
    assert due[0].sum() == 2 and due[1].sum() >= 1 and not due[2].any()
    assert not np.array_equal(due[0], due[1])
    np.testing.assert_array_equal(np.asarray(up_g.due), due)
    for a, b in zip(
        jax.tree_util.tree_leaves((whole.slow, up_w, log_w.e)),
        jax.tree_util.tree_leaves((groups.slow, up_g, log_g.e)),
        strict=True,
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="rollouts_at_once"):
        loops.SlowUpdateConfig(rollouts_at_once=-1)


def test_new_weights_take_effect_at_the_first_block_start_after_the_latency(
    pendulum, pendulum_net, pendulum_program
):
    """An update due at 2.5 s with latency 0.3 s in blocks of 0.5 s: every command
    before 3.0 s is the one the run without updates sends, the command at 3.0 s is not
    (the weights in use change between blocks only)."""
    _, _, inputs, run, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 10.0, 2.5, latency=0.3
    )
    _, log_up, updates = run(inputs, schedule)
    _, log_never, _ = run(inputs, schedule.replace(first_update_time=jnp.float32(jnp.inf)))
    assert bool(np.asarray(updates.accepted).any())
    switch = round(3.0 / pendulum.control_dt)
    a, b = np.asarray(log_up.theta_m), np.asarray(log_never.theta_m)
    np.testing.assert_array_equal(a[:switch], b[:switch])
    assert not np.array_equal(a[switch], b[switch])


def test_slow_update_never_touches_a(pendulum, pendulum_net, pendulum_program):
    """With the fast law off, â stays at its initial value through every update,
    while the regressor's weights change."""
    _, _, inputs, run, schedule = _pendulum_setup(
        pendulum, pendulum_net, pendulum_program, 1.0, 2.0
    )
    inputs = inputs.replace(adapt_on_time=jnp.float32(jnp.inf))
    final, _, updates = run(inputs, schedule)
    # updates at 2 and 3 s; the one due at the final block (4 s) could never act and is
    # not run
    due = np.asarray(updates.due)
    assert int(due.sum()) == 2
    # the blocks without an update record zeros (UpdateLog's contract)
    for field in ("mse_before", "mse_after", "samples", "weight_change"):
        np.testing.assert_array_equal(np.asarray(getattr(updates, field))[~due], 0)
    assert not np.asarray(updates.accepted)[~due].any()
    np.testing.assert_array_equal(np.asarray(final.fast.ctrl.a_hat), np.asarray(inputs.net.a))
    np.testing.assert_array_equal(
        np.asarray(final.slow.active["stats"].std), np.asarray(inputs.net.regressor["stats"].std)
    )
    w0 = jax.tree_util.tree_leaves(inputs.net.regressor["weights"])
    w1 = jax.tree_util.tree_leaves(final.slow.active["weights"])
    assert any(
        not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(w0, w1, strict=True)
    )


def _sine_buffer(n: int, command=lambda q, i: 1.1 * q):
    """A 1-joint buffer of ``n`` samples at 100 Hz along ``q = 0.3 sin(π t)``, each
    sample's command ``command(q, i)``."""
    buf = loops.buffer_init(n, 1)
    t = np.arange(n) * 0.01
    q = 0.3 * np.sin(2 * np.pi * 0.5 * t)
    qd = 0.3 * np.pi * np.cos(2 * np.pi * 0.5 * t)
    for i in range(n):
        buf = loops.buffer_push(
            buf, jnp.asarray([command(q[i], i)]), jnp.asarray([q[i]]), jnp.asarray([qd[i]]), True
        )
    return buf


def test_an_update_that_fits_worse_is_rejected(pendulum, pendulum_net):
    """With ``require_improvement`` an update whose weights fit the buffer worse
    (here: a learning rate of 1, which wrecks the fit) is not applied."""
    net, params, _ = pendulum_net
    cfg = loops.SlowUpdateConfig(steps=5, batch_size=32)
    gains = loops.slow_update_gains(learning_rate=1.0)
    buf = _sine_buffer(64)
    new, info = jax.jit(
        lambda b: loops.slow_update(
            net, cfg, params.regressor, params.a, b, 0.01, jax.random.PRNGKey(0), gains
        )
    )(buf)
    assert not bool(info.accepted)
    for a, b in zip(
        jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(params.regressor), strict=True
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _held_out_update(net, params, heldout_target, train_target):
    """One slow update with every 4th stretch of 20 samples held out, on a 1-joint
    buffer whose training samples have ``train_target(q)`` and whose held-out ones
    ``heldout_target(i)`` (``None``: the training target there too)."""
    cfg = loops.SlowUpdateConfig(steps=20, batch_size=32, holdout=4, chunk=20)
    gains = loops.slow_update_gains(learning_rate=3e-3)
    held = (np.arange(200) // 20) % 4 == 3
    buf = _sine_buffer(
        200,
        lambda q, i: (
            train_target(q) if heldout_target is None or not held[i] else heldout_target(i)
        ),
    )
    new, info = jax.jit(
        lambda b: loops.slow_update(
            net, cfg, params.regressor, params.a, b, 0.01, jax.random.PRNGKey(0), gains
        )
    )(buf)
    return buf, new, info


def test_an_update_is_kept_only_if_it_lowers_the_held_out_error(pendulum_net):
    """Held-out stretches decide alone, at the margin: their targets halfway between
    the old and the trained weights' predictions, nudged by ±2 % of the difference
    towards one or the other. The training samples, hence the trained weights, are
    the same in both; only the nudge toward them is kept."""
    net, params, _ = pendulum_net
    target = lambda q: 1.1 * q  # noqa: E731
    buf, trained, info = _held_out_update(net, params, None, target)
    assert bool(info.accepted)  # the same function held out: the update generalises
    x, _, _ = loops.buffer_samples(buf, 0.01, 5)

    def predict(regressor):
        f = lambda xi: net.sample_regressor(regressor, xi[1], xi[0], xi[3]) @ params.a  # noqa: E731
        return np.asarray(jax.vmap(f)(x))[:, 0]

    before, after = predict(params.regressor), predict(trained)
    for nudge, kept in ((0.02, trained), (-0.02, params.regressor)):
        mid = lambda i, e=nudge: 0.5 * (before[i] + after[i]) + e * (after[i] - before[i])  # noqa: E731
        _, new, info = _held_out_update(net, params, mid, target)
        assert bool(info.accepted) == (nudge > 0)
        if nudge > 0:  # kept: its held-out error, just below the old one
            assert float(info.mse_after) < float(info.mse_before) < 1.2 * float(info.mse_after)
        else:  # rejected: the old weights and their error
            assert float(info.mse_after) == float(info.mse_before)
        leaves = zip(jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(kept), strict=True)
        for a, b in leaves:
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_bad_schedule_is_rejected():
    with pytest.raises(ValueError, match="before collect_on_time"):
        slow_schedule(collect_on_time=10.0, first_update_time=5.0)
    with pytest.raises(ValueError, match="period must be > 0"):
        slow_schedule(period=0.0)


def test_velocity_slope_is_the_finite_difference_and_gates_the_update(pendulum_net):
    """``velocity_slope`` against central differences of the network's command in
    its measured-velocity slot; with ``slope_tolerance`` an update is kept only when
    the change it makes to that slope (``info.slope_change``) is within the tolerance
    (the MSE rule off, so that the slope alone decides)."""
    from nacjax.loops.slow_update import velocity_slope

    net, params, _ = pendulum_net
    buf = _sine_buffer(200)
    x, _, usable = loops.buffer_samples(buf, 0.01, 5)
    w = usable.astype(jnp.float32)
    slope = float(
        velocity_slope(net, params.regressor["weights"], params.regressor["stats"], params.a, x, w)[
            0
        ]
    )
    h = 1e-2
    p = params.regressor

    def command(xi, qd2):
        return float((net.regressor(p, xi[0], xi[1], qd2, xi[3]) @ params.a)[0])

    xs = np.asarray(x)[np.asarray(usable)]
    fd = np.mean([(command(xi, xi[2] + h) - command(xi, xi[2] - h)) / (2 * h) for xi in xs])
    np.testing.assert_allclose(slope, fd, rtol=2e-2, atol=1e-5)

    def update(tol):
        cfg = loops.SlowUpdateConfig(
            steps=20, batch_size=32, require_improvement=False, slope_tolerance=tol
        )
        gains = loops.slow_update_gains(learning_rate=3e-3)
        return jax.jit(
            lambda b: loops.slow_update(
                net, cfg, params.regressor, params.a, b, 0.01, jax.random.PRNGKey(0), gains
            )
        )(buf)[1]

    free = update(1e3)
    change = float(free.slope_change)
    assert bool(free.accepted) and change > 0
    assert not bool(update(0.5 * change).accepted)
    assert bool(update(2.0 * change).accepted)


def test_the_buffer_error_in_batches_is_the_whole_buffers(pendulum_net):
    """``eval_batch``: the buffer's error measured a few samples at a time (a remainder
    batch included: 61 samples in batches of 8) is the whole buffer's mean, against an
    independent NumPy mean of the per-sample errors; the update it judges keeps the same
    weights and the same decision."""
    from nacjax.bench.workloads import random_full_buffer
    from nacjax.loops.slow_update import SlowUpdateConfig, buffer_mse, slow_update_gains

    net, params, _ = pendulum_net
    buf = random_full_buffer(61, 1, seed=3)
    x, y, usable = loops.buffer_samples(buf, 0.01, 5)
    w = jnp.asarray(usable, jnp.float32)
    reg = params.regressor
    pred = np.asarray(
        jax.vmap(lambda xi: net.sample_regressor(reg, xi[1], xi[0], xi[3]) @ params.a)(x)
    )
    expected = np.sum(np.asarray(w) * np.sum((pred - np.asarray(y)) ** 2, -1)) / np.sum(w)
    for batch in (0, 8, 61, 100):
        got = buffer_mse(net, reg["weights"], reg["stats"], params.a, x, y, w, batch)
        np.testing.assert_allclose(float(got), expected, rtol=1e-5)
    runs = [
        loops.slow_update(
            net,
            SlowUpdateConfig(steps=5, batch_size=16, eval_batch=b),
            reg,
            params.a,
            buf,
            0.01,
            jax.random.PRNGKey(0),
            slow_update_gains(),
        )
        for b in (0, 8)
    ]
    (w0, i0), (w8, i8) = runs
    assert bool(i0.accepted) == bool(i8.accepted)
    np.testing.assert_allclose(float(i8.mse_before), float(i0.mse_before), rtol=1e-5)
    np.testing.assert_allclose(float(i8.mse_after), float(i0.mse_after), rtol=1e-5)
    for a, b in zip(jax.tree_util.tree_leaves(w0), jax.tree_util.tree_leaves(w8), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="eval_batch"):
        SlowUpdateConfig(eval_batch=-1)


def _dot_precisions(jaxpr) -> set:
    """Every ``dot_general``'s precision in ``jaxpr`` and its sub-jaxprs."""
    out = set()
    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "dot_general":
            out.add(str(eqn.params["precision"]))
        for v in eqn.params.values():
            for sub in v if isinstance(v, tuple | list) else (v,):
                sub = getattr(sub, "jaxpr", sub)  # a ClosedJaxpr's jaxpr
                if hasattr(sub, "eqns"):
                    out |= _dot_precisions(sub)
    return out


def test_the_update_precision_reaches_every_product_of_the_update_alone(pendulum_net):
    """``update.precision``: every matrix product the update traces (Adam's gradient
    steps, the buffer's error before and after) carries it; a bad name is a
    ConfigError, not JAX's. The fast loop's network is not inside the update, so it
    keeps the process's precision (the CPU computes every precision alike: only the
    traced program can show it)."""
    from nacjax.bench.workloads import random_full_buffer
    from nacjax.loops.slow_update import SlowUpdateConfig, slow_update_gains
    from nacjax.scenario.common import ConfigError
    from nacjax.scenario.sections import UpdateSection

    net, params, _ = pendulum_net
    buf = random_full_buffer(61, 1, seed=3)

    def traced(precision):
        cfg = SlowUpdateConfig(steps=2, batch_size=8, precision=precision)
        fn = lambda b: loops.slow_update(  # noqa: E731
            net,
            cfg,
            params.regressor,
            params.a,
            b,
            0.01,
            jax.random.PRNGKey(0),
            slow_update_gains(),
        )
        return _dot_precisions(jax.make_jaxpr(fn)(buf).jaxpr)

    tf32 = traced("tensorfloat32")
    # JAX's 'tensorfloat32' is XLA's HIGH
    assert tf32 == {"(Precision.HIGH, Precision.HIGH)"}, tf32
    assert traced("highest") == {"(Precision.HIGHEST, Precision.HIGHEST)"}
    fast = _dot_precisions(jax.make_jaxpr(lambda p: net.apply(p, *jnp.ones((4, 1))))(params).jaxpr)
    assert fast and not any("Precision.HIGH," in p for p in fast), fast
    with pytest.raises(ConfigError, match="update.precision"):
        UpdateSection(precision="half")
