"""Figures (matplotlib, Agg backend): written as PNG next to each result."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def error_figure(
    path: Path,
    t,
    curves: dict[str, np.ndarray],
    joints: list[str],
    title: str,
    t_min: float = 0.0,
    events: dict[str, float] | None = None,
    log_y: bool = False,
    max_points: int = 6000,
) -> Path:
    """Absolute tracking error per joint over time, one line per system/controller.

    ``curves`` maps a label to an ``(T, n)`` error array; one panel per joint in ``joints``
    (names of columns ``0..n-1``). Long logs are thinned to about ``max_points``.
    """
    t = np.asarray(t)
    keep = t >= t_min
    step = max(1, int(keep.sum()) // max_points)
    keep = keep & (np.arange(t.size) % step == 0)
    n = len(joints)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.6 * n + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        for label, err in curves.items():
            ax.plot(t[keep], np.abs(np.asarray(err)[keep, j]), lw=0.9, label=label)
        ax.set_ylabel(f"|e| {joints[j]}\n(rad)", fontsize=8)
        if log_y:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        for name, te in (events or {}).items():
            ax.axvline(te, color="k", lw=0.6, ls=":")
            if j == 0:
                ax.text(te, ax.get_ylim()[1], name, fontsize=7, va="bottom", ha="center")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def tracking_figure(
    path: Path,
    t,
    q_d,
    curves: dict[str, np.ndarray],
    joints: list[int],
    names: list[str],
    title: str,
    max_points: int = 6000,
) -> Path:
    """Desired against actual positions (top) and the errors (bottom) of some joints."""
    t, q_d = np.asarray(t), np.asarray(q_d)
    sel = slice(None, None, max(1, t.size // max_points))
    fig, axes = plt.subplots(2, len(joints), figsize=(4 * len(joints), 5), sharex=True)
    axes = np.asarray(axes).reshape(2, len(joints))
    for c, j in enumerate(joints):
        axes[0, c].plot(t[sel], q_d[sel, j], "k--", lw=1.0, label="desired")
        for label, q in curves.items():
            q = np.asarray(q)
            axes[0, c].plot(t[sel], q[sel, j], lw=0.9, label=label)
            axes[1, c].plot(t[sel], q[sel, j] - q_d[sel, j], lw=0.9, label=label)
        axes[0, c].set_title(f"joint {j + 1} ({names[j]})", fontsize=9)
        axes[0, c].set_ylabel("position (rad)", fontsize=8)
        axes[1, c].set_ylabel("error (rad)", fontsize=8)
        axes[1, c].set_xlabel("time (s)")
        for ax in axes[:, c]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def ratio_figure(
    path: Path,
    table: list[dict],
    ratio_key: str,
    by: str | None,
    xlabel: str | None = None,
    log: bool = True,
) -> Path:
    """Last-window error against the update period (or the grid axis ``ratio_key``
    with ``xlabel``), one curve per ``by`` value (mean over the other grid axes;
    diverged points drawn as crosses at the top)."""
    groups: dict = {}
    for row in table:
        groups.setdefault(row.get(by) if by else "all", []).append(row)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    top = max((r["frobenius"][-1] for r in table if not r["diverged"]), default=1.0)
    for label, rows in sorted(groups.items(), key=lambda kv: str(kv[0])):
        xs = sorted({r[ratio_key] for r in rows})
        ys, bad = [], []
        for x in xs:
            vals = [r["frobenius"][-1] for r in rows if r[ratio_key] == x and not r["diverged"]]
            ys.append(np.mean(vals) if vals else np.nan)
            if any(r["diverged"] for r in rows if r[ratio_key] == x):
                bad.append(x)
        name = f"{by} = {label}" if by else "all points"
        (line,) = ax.plot(xs, ys, "o-", ms=3, label=name)
        if bad:
            ax.plot(bad, [top * 1.1] * len(bad), "x", color=line.get_color())
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel or f"{ratio_key} (regressor update period, s)")
    ax.set_ylabel("Frobenius norm of the error, last window (rad)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    what = ratio_key if xlabel else "the update period"
    ax.set_title(f"Error after learning against {what} (x: diverged)", fontsize=10)
    return _save(fig, path)


def heatmap_figure(path: Path, table: list[dict], x_key: str, y_key: str) -> Path:
    """Mean last-window error over two grid axes (diverged points excluded, marked x)."""
    xs = sorted({r[x_key] for r in table}, key=float)
    ys = sorted({r[y_key] for r in table}, key=float)
    grid = np.full((len(ys), len(xs)), np.nan)
    bad = np.zeros_like(grid, dtype=bool)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            rows = [r for r in table if r[x_key] == x and r[y_key] == y]
            vals = [r["frobenius"][-1] for r in rows if not r["diverged"]]
            grid[i, j] = np.mean(vals) if vals else np.nan
            bad[i, j] = any(r["diverged"] for r in rows)
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(xs), 1.2 + 0.5 * len(ys)))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=7, rotation=45)
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=7)
    for i, j in zip(*np.nonzero(bad), strict=True):
        ax.text(j, i, "x", ha="center", va="center", color="red")
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    fig.colorbar(im, ax=ax, label="last-window Frobenius (rad)")
    return _save(fig, path)


def soak_figure(path: Path, laws: dict[str, dict], title: str) -> Path:
    """Error per window, ‖â‖ and the regressor's weight norm over a long run, one line
    per adaptation law; payload changes as dotted lines (``laws[name]`` is the soak's
    ``metrics.json``)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    labels = ("Frobenius per window (rad)", "‖â‖", "regressor weight norm")
    for name, m in laws.items():
        end = [b / 60 for _, b in m["windows"]]
        for ax, key in zip(axes, ("frobenius", "a_norm", "regressor_norm"), strict=True):
            ax.plot(end, m[key], "-", lw=1.0, marker="o", ms=2, label=name)
    first = next(iter(laws.values()))
    events = first["payload_events"]
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        for ts, kg in zip(events["time_s"], events["mass_kg"], strict=True):
            ax.axvline(ts / 60, color="k", lw=0.5, ls=":")
            if ax is axes[0]:
                ax.text(ts / 60, ax.get_ylim()[1], f"{kg:.1f} kg", fontsize=6, ha="left")
    axes[0].legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel("time (min)")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def scaling_figure(path: Path, scaling: dict, title: str) -> Path:
    """``nacjax bench``'s scaling tables: wall time of one batch against the horizon,
    the number of joints and the regressor width N."""
    panels = [
        ("horizon", "sim_s", "horizon (simulated s)"),
        ("joints", "joints", "joints (chain of links)"),
        ("n_features", "n_features", "N (regressor width, Baxter)"),
    ]
    panels = [p for p in panels if scaling.get(p[0])]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.2), squeeze=False)
    for ax, (key, col, label) in zip(axes[0], panels, strict=True):
        rows = scaling[key]
        ax.plot([r[col] for r in rows], [r["run_s"] for r in rows], "o-")
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel(f"run s (batch {rows[0]['batch']})", fontsize=8)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def throughput_figure(path: Path, r: dict) -> Path:
    """``nacjax bench``'s throughput: env-steps/s against the batch, one curve per
    workload and physics, the baselines as horizontal lines (``r`` is its result)."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for kind in ("learning", "adaptive", "pd"):
        for phys in ("mjx", "c"):
            rows = [
                x
                for x in r["rollouts"]
                if x["workload"] == kind and x.get("physics", "mjx") == phys and "run_s" in x
            ]
            if rows:
                ax.plot(
                    [x["batch"] for x in rows],
                    [x["env_steps_per_s"] for x in rows],
                    "o-" if phys == "mjx" else "s-",
                    label=f"nacjax {kind} ({'MJX' if phys == 'mjx' else 'MuJoCo C'} physics)",
                )
    for x in r["baselines"]:
        ax.axhline(
            x["env_steps_per_s"],
            ls="--",
            lw=0.8,
            label=f"{x['workload']} (batch {x['batch']})",
            color="gray" if "sequential" in x["workload"] else "k",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("batch (rollouts)")
    ax.set_ylabel("env-steps/s (physics steps)")
    ax.set_title(f"Throughput, {r['device']}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _save(fig, path)


def tune_figure(path: Path, report: dict) -> Path:
    """Training loss per iteration of ``nacjax tune`` (taken-back steps marked), and
    the held-out error before and after (``report`` is its ``report.json``)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    loss = [np.nan if x is None else x for x in report["loss"]]
    it = np.arange(1, len(loss) + 1)
    ax.plot(it, loss, "o-", ms=3, lw=1.0, label="training trajectories (mean)")
    for r in report["rejected_iterations"]:
        ax.axvline(r + 1, color="r", lw=0.6, ls=":")
    h = report["heldout"]
    ax.plot([1], [h["initial"]], "ks", ms=5, label="held-out, initial")
    ax.plot([len(loss)], [h["final"]], "k^", ms=6, label="held-out, tuned")
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("Frobenius norm of the error (rad)")
    ax.set_title(f"nacjax tune {report['scenario']}: {', '.join(report['params'])}", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _save(fig, path)


def closed_loop_figure(path: Path, report: dict) -> Path:
    """Closed-loop training: the training rollouts' error per iteration and the
    held-out error where it was measured (``report`` is its ``report.json``)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    hist = report["history"]
    ax.plot(
        [h["iteration"] for h in hist],
        [h["train"] for h in hist],
        "o-",
        ms=3,
        lw=1.0,
        label="training rollouts (mean, before the step)",
    )
    held = [(0, report["heldout_start"])] + [
        (h["iteration"], h["heldout"]) for h in hist if "heldout" in h
    ]
    ax.plot(*zip(*held, strict=True), "ks-", ms=4, lw=0.8, label="held-out rollouts (mean)")
    ax.axvline(report["best_iteration"], color="g", lw=0.8, ls=":", label="kept")
    ax.set_xlabel("iteration")
    ax.set_ylabel("Frobenius norm of the error (rad)")
    ax.set_title(f"closed-loop training on {report['scenario']}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def identify_figure(path: Path, t, measured, before, after, joints, report: dict) -> Path:
    """``nacjax identify``: each joint's measured position against the segments
    simulated with the starting and the fitted parameters."""
    n = len(joints)
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 1.6 + 1.3 * n), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t, measured[:, j], "k.", ms=1.5, label="measured")
        ax.plot(
            t, before[:, j], "-", lw=0.8, color="tab:orange", alpha=0.8, label="starting values"
        )
        ax.plot(t, after[:, j], "-", lw=0.9, color="tab:blue", label="identified")
        ax.set_ylabel(f"{joints[j]} (rad)", fontsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1, 0].set_xlabel("time (s); each segment simulated from its own initial state")
    f = report["fit"]
    axes[0, 0].set_title(
        f"nacjax identify {', '.join(report['params'])}: position RMS "
        f"{f['rms_before']:.2e} -> {f['rms_after']:.2e} rad",
        fontsize=9,
    )
    return _save(fig, path)


def latency_figure(path: Path, logs: dict[str, dict], rate_hz: float) -> Path:
    """``nacjax realtime``: histograms of each system's read-to-write latency and of the
    state's lateness against the tick's start, apart for ticks with a slow update
    running; the tick's period marked."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    period_ms = 1e3 / rate_hz
    for ax, key, name in (
        (axes[0], "latency_s", "read-to-write latency"),
        (axes[1], "late_s", "lateness of the state"),
    ):
        values = [1e3 * np.asarray(log[key][:, 0]) for log in logs.values()]
        top = max([period_ms] + [float(np.nanmax(v)) for v in values if v.size])
        bins = np.logspace(-3, np.log10(max(top, 1e-2)) + 0.1, 60)
        for label, log in logs.items():
            ms = 1e3 * np.asarray(log[key][:, 0])
            busy = np.asarray(log["updating"][:, 0]) > 0
            ax.hist(ms[~busy], bins=bins, histtype="step", label=f"{label}")
            if busy.any():
                ax.hist(
                    ms[busy], bins=bins, histtype="step", ls="--", label=f"{label}, update running"
                )
        ax.axvline(period_ms, color="k", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"{name} (ms); dotted: the period")
        ax.set_ylabel("ticks")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return _save(fig, path)
