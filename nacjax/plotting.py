"""Figures (matplotlib, Agg backend): written as PNG next to each result."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def error_figure(
    path: Path,
    t,
    curves: dict[str, np.ndarray],
    joints: list[str],
    title: str,
    t_min: float = 0.0,
    events: dict[str, float] | None = None,
) -> Path:
    """Absolute tracking error per joint over time, one line per system/controller.

    ``curves`` maps a label to an ``(T, n)`` error array; one panel per joint in ``joints``
    (names of columns ``0..n-1``).
    """
    t = np.asarray(t)
    keep = t >= t_min
    n = len(joints)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.6 * n + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        for label, err in curves.items():
            ax.plot(t[keep], np.abs(np.asarray(err)[keep, j]), lw=0.9, label=label)
        ax.set_ylabel(f"|e| {joints[j]}\n(rad)", fontsize=8)
        ax.grid(alpha=0.3)
        for name, te in (events or {}).items():
            ax.axvline(te, color="k", lw=0.6, ls=":")
            if j == 0:
                ax.text(te, ax.get_ylim()[1], name, fontsize=7, va="bottom", ha="center")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
