"""Calibrate Baxter's drive on the paper's PD baseline, and only on it (calibration v2).

The paper's Table I PD column (K₁ = 0.2, K₂ = 0.1, 100 Hz, 2500 samples) is the one
measurement of the real arm we have. This script chooses the unpublished drive
parameters (:mod:`nacjax.plants.drive`) so that the simulated PD baseline on the exp1
protocol (reference seed 101, 25 s) reproduces that column per joint: its ℓ₂, its ℓ∞
*and* its shape, peak over RMS (``ℓ∞ √2500 / ℓ₂``: 1.6-2.0 on the robot, a smooth
error; ringing gives 3-4). The adaptive controller plays no part: its numbers on the
calibrated plant are the prediction.

Several physical explanations fit the column, so the script fits three *families*,
each with per-joint servo time constant ``τ`` and damping across the spring (set
from a damping ratio ``ζ`` of each joint's spring mode, ``c = 2 ζ √(K M_ii)`` at the
start pose) free, and the rest fixed:

- ``servo``: the servo alone (no extra joint friction, no latency);
- ``servo-viscous``: plus the RPI flexible model's joint viscous friction
  (7 7 5 5 3 3 3 N·m·s/rad);
- ``servo-latency``: plus a command latency of one whole tick (10 ms at 100 Hz).

Gravity compensation is on in all (Rethink's is always applied); no integral
action and no rate limit (neither is quantified anywhere).

Search, per family: a grid over (τ, ζ) that every joint takes at once (one batch of
rollouts; the joints are weakly coupled), each joint keeping its best; then rounds of
multiplicative steps around each joint's choice, every joint stepping at once, each
keeping its best; a round's combined choice is checked by a rollout of its own and
kept only if it fits better. ζ stays below 1.5 and below the bound of explicit
integration (:data:`EXPLICIT_MARGIN`). A joint's loss is
``log(ℓ₂/ℓ₂ᵖ)² + log(ℓ∞/ℓ∞ᵖ)² + log(pk/pkᵖ)²``.

For each fit the script also measures, on the fitted plant:

- the rounding band: PD with the measurement perturbed by ``--noise`` (1e-7 rad,
  rad/s; five noise seeds), the spread of each joint's ℓ₂ against the recorded run;
- PD over five more reference seeds of the protocol (102-106), not fitted.

    python scripts/calibrate_baxter.py [--rounds 4] [--write servo]

writes ``benchmarks/results/DATE-DEVICE-calibrate_baxter.{json,md}`` (the search,
the chosen values, the residual per joint) and, with ``--write FAMILY``,
``assets/baxter_drive.json`` (what ``plants.baxter(drive='rethink')`` loads) from
that family, and the other families' fits as ``assets/baxter_drive_<family>.json``
(``drive='rethink-<family>'``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import nacjax
from nacjax import controllers, loops, plants, references
from nacjax.bench.timing import result_header, write_result
from nacjax.metrics import per_joint_norms
from nacjax.plants import mujoco_c

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
PAPER_L2 = np.array([2.7368, 1.8055, 2.0676, 2.6028, 7.4070, 5.9475, 4.7206])
PAPER_LINF = np.array([0.0885, 0.0715, 0.0706, 0.0955, 0.2534, 0.2274, 0.1873])
SAMPLES = 2500
PAPER_PEAK = PAPER_LINF * np.sqrt(SAMPLES) / PAPER_L2
RPI_VISCOUS = np.array([7.0, 7.0, 5.0, 5.0, 3.0, 3.0, 3.0])  # N·m·s/rad, the RPI model
FIXED = {"gravity_ff": 1.0, "servo_ki": 0.0, "rate_limit": np.inf}
FAMILIES = {
    "servo": {"latency_steps": 0, "viscous": 0.0},
    "servo-viscous": {"latency_steps": 0, "viscous": RPI_VISCOUS.tolist()},
    "servo-latency": {"latency_steps": 10, "viscous": 0.0},
}
ZETA_MAX = 1.5  # the largest damping ratio searched
# Damping across the spring and the drive's viscous friction act as explicit torques on
# the 1 ms physics step: stable only while dt λ_max(M⁻¹ (C + D)) < 2 at every pose. The
# search keeps each joint's total below half that bound on the diagonal
# (dt (c_j + D_j) max over poses of (M⁻¹)_jj ≤ 0.5) and checks the whole matrix after.
EXPLICIT_MARGIN = 0.5
POSES = 2000  # random poses in the joint ranges for those bounds
BATCH = 24  # rollouts per compiled call
SEEDS = (102, 103, 104, 105, 106)


class Evaluator:
    """PD on the exp1 protocol for a batch of drives (and reference seeds, noise keys)."""

    def __init__(self):
        plant = plants.baxter(control_dt=0.01)
        physics = "c" if mujoco_c.runs_drive() else "mjx"
        self.plant = plants.with_physics(plant, physics)
        ctrl = controllers.make_controller(None, kind="pd", plant=self.plant)
        run = loops.make_rollout(self.plant, ctrl, loops.LoopConfig(SAMPLES))
        self.run = nacjax.jit(jax.vmap(run), mjx=physics == "mjx")
        self.gains = controllers.default_gains(7)  # the paper's K1 = 0.2, K2 = 0.1
        self.inputs = {s: self._inputs(s) for s in (101, *SEEDS)}
        self.critical = self._critical_damping(self.inputs[101].q0)
        self.inverse_mass = self._inverse_mass_at_poses()

    def _inverse_mass_at_poses(self):
        """``M⁻¹`` of the arm at :data:`POSES` random poses, ``(POSES, 7, 7)``."""
        m = mujoco.MjModel.from_xml_path(self.plant.path)
        d = mujoco.MjData(m)
        jr = np.asarray(self.plant.joint_range)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(POSES):
            d.qpos[:7] = rng.uniform(jr[:, 0], jr[:, 1])
            mujoco.mj_forward(m, d)
            full = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, full)
            out.append(np.linalg.inv(full[:7, :7]))
        return np.stack(out)

    def zeta_cap(self, family: str) -> np.ndarray:
        """The largest ζ per joint within the explicit-damping margin."""
        dt = self.plant.timestep
        total = EXPLICIT_MARGIN / (dt * self.inverse_mass[:, range(7), range(7)].max(0))
        viscous = np.broadcast_to(np.asarray(FAMILIES[family]["viscous"], float), (7,))
        return np.clip((total - viscous) / self.critical, 0.0, ZETA_MAX)

    def explicit_stability(self, drive: dict) -> float:
        """``max over poses of dt λ_max(M⁻¹ (C + D))`` (explicit Euler needs < 2)."""
        c = np.asarray(drive["spring_damping"]) + np.broadcast_to(drive["viscous"], (7,))
        h = np.sqrt(c)
        lam = np.linalg.eigvalsh(h[:, None] * self.inverse_mass * h[None, :]).max()
        return float(self.plant.timestep * lam)

    def _inputs(self, seed):
        ref = references.random_sinusoids(
            seed, np.asarray(self.plant.joint_range), freq_range=(0.1, 0.25), fill=0.4
        )
        return loops.make_inputs(self.plant, ref, self.gains)

    def _critical_damping(self, q0):
        """``2 √(K M_ii)`` per joint at ``q0`` (N·m·s/rad): ζ = 1 of each spring mode."""
        m = mujoco.MjModel.from_xml_path(self.plant.path)
        d = mujoco.MjData(m)
        d.qpos[:7] = np.asarray(q0)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        return 2.0 * np.sqrt(np.asarray(self.plant.stiffness) * np.diag(full)[:7])

    def drive(self, family: str, tau, zeta) -> dict:
        return {
            **FIXED,
            **FAMILIES[family],
            "servo_tau": np.asarray(tau, float).tolist(),
            "spring_damping": (np.asarray(zeta) * self.critical).tolist(),
        }

    def __call__(self, drives: list[dict], seeds=None, noise=0.0, keys=None) -> list[dict]:
        """Per-joint ``l2``, ``linf``, ``peak`` of each drive (optionally per seed, key)."""
        n = len(drives)
        seeds = seeds or [101] * n
        keys = keys or [0] * n
        out = []
        for i in range(0, n, BATCH):
            chunk = list(range(i, min(n, i + BATCH)))
            rows = []
            for k in chunk + [chunk[-1]] * (BATCH - len(chunk)):  # one compiled shape
                var = plants.nominal(
                    self.plant,
                    drive=plants.drive(7, **drives[k]),
                    noise_std_q=noise,
                    noise_std_qd=noise,
                )
                rows.append(
                    self.inputs[seeds[k]].replace(variation=var, key=jax.random.PRNGKey(keys[k]))
                )
            batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *rows)
            _, log = self.run(batch)
            e = np.asarray(log.e, np.float64)
            for j in range(len(chunk)):
                norms = {k: np.asarray(v) for k, v in per_joint_norms(e[j]).items()}
                with np.errstate(divide="ignore", invalid="ignore"):
                    norms["peak"] = norms["linf"] * np.sqrt(SAMPLES) / norms["l2"]
                out.append(norms)
        return out


def joint_loss(norms) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        loss = (
            np.log(norms["l2"] / PAPER_L2) ** 2
            + np.log(norms["linf"] / PAPER_LINF) ** 2
            + np.log(norms["peak"] / PAPER_PEAK) ** 2
        )
    return np.where(np.isfinite(loss), loss, 1e6)


def fit(evaluate: Evaluator, family: str, rounds: int, progress=print) -> dict:
    """Per-joint (τ, ζ) of one family; the search's history and the fitted norms."""
    t0 = time.perf_counter()
    cap = evaluate.zeta_cap(family)
    grid = list(itertools.product(np.geomspace(0.02, 0.8, 12), (0.05, 0.2, 0.5, 1.0)))
    tau, zeta = np.zeros(7), np.zeros(7)
    kept, history = None, []
    for r in range(rounds + 1):
        if r == 0:
            cands = [(np.full(7, a), np.minimum(b, cap)) for a, b in grid]
        else:
            shrink = 1.0 / r
            steps = itertools.product((0.7, 0.85, 1.0, 1.2, 1.4), (0.6, 1.0, 1.6))
            cands = [(tau * ft**shrink, np.minimum(zeta * fz**shrink, cap)) for ft, fz in steps]
        results = evaluate([evaluate.drive(family, a, b) for a, b in cands])
        losses = np.stack([joint_loss(x) for x in results])  # (candidates, joints)
        best = losses.argmin(0)
        tau = np.array([cands[best[j]][0][j] for j in range(7)])
        zeta = np.array([cands[best[j]][1][j] for j in range(7)])
        trial = evaluate([evaluate.drive(family, tau, zeta)])[0]
        loss = joint_loss(trial)
        if kept is None or loss.sum() < kept["loss"].sum():
            kept = {"tau": tau.copy(), "zeta": zeta.copy(), "norms": trial, "loss": loss}
        else:
            tau, zeta = kept["tau"].copy(), kept["zeta"].copy()
        history.append(
            {
                "round": r,
                "candidates": len(cands),
                "servo_tau": tau.tolist(),
                "zeta": zeta.tolist(),
                "loss": float(kept["loss"].sum()),
            }
        )
        progress(
            f"{family} round {r}: {len(cands)} rollouts, loss {loss.sum():.3f} "
            f"(kept {kept['loss'].sum():.3f}); tau {np.round(tau * 1e3).tolist()} ms, "
            f"zeta {np.round(zeta, 2).tolist()}"
        )
    kept["history"] = history
    kept["seconds"] = round(time.perf_counter() - t0, 1)
    return kept


def rounding_band(evaluate: Evaluator, drive: dict, noise: float, runs: int = 5) -> dict:
    """Spread of PD's per-joint ℓ₂ under ``runs`` measurement perturbations of ``noise``."""
    rec = evaluate([drive])[0]["l2"]
    pert = np.stack(
        [r["l2"] for r in evaluate([drive] * runs, noise=noise, keys=list(range(1, runs + 1)))]
    )
    dev = 100 * np.abs(pert / rec - 1)  # (runs, joints), %
    return {
        "noise": noise,
        "runs": runs,
        "median_percent": np.median(dev, 0).tolist(),
        "max_percent": dev.max(0).tolist(),
    }


def other_seeds(evaluate: Evaluator, drive: dict) -> dict:
    rows = evaluate([drive] * len(SEEDS), seeds=list(SEEDS))
    l2 = np.stack([r["l2"] for r in rows]) / PAPER_L2
    peak = np.stack([r["peak"] for r in rows])
    return {
        "seeds": list(SEEDS),
        "l2_ratio_median": np.median(l2, 0).tolist(),
        "l2_ratio_min": l2.min(0).tolist(),
        "l2_ratio_max": l2.max(0).tolist(),
        "peak_median": np.median(peak, 0).tolist(),
    }


def _row(label, values, fmt="{:.2f}") -> str:
    return f"| {label} | " + " | ".join(fmt.format(v) for v in values) + " |"


def markdown(result: dict) -> str:
    md = [
        f"# Baxter drive calibrated on the paper's PD baseline, v2 ({result['date']}, {result['device']})",
        "",
        f"Command: `{result['command']}`; {result['protocol']}; {result['wall_s']} s.",
        "Criteria (issue: PD's shape): ℓ₂ and ℓ∞ within ×1.5 of the paper per joint,",
        "peak/RMS within ±25 %, PD's ℓ₂ moved ≤ 2 % by 1e-7 perturbations.",
        "",
        _row("paper", NAMES, "{}").replace("| paper |", "| | "),
        "|---|" + "---|" * 7,
        _row("paper PD ℓ₂", PAPER_L2),
        _row("paper PD ℓ∞", PAPER_LINF, "{:.3f}"),
        _row("paper peak/RMS", PAPER_PEAK),
    ]
    for name, f in result["fits"].items():
        md += [
            "",
            f"**{name}** ({FAMILIES[name]}), loss {f['loss']:.3f}, criteria met: "
            f"{f['criteria_met']}; explicit damping max dt λ(M⁻¹(C + D)) over {POSES} poses "
            f"{f['explicit_stability']:.2f} (< 2 stable)",
            "",
            "| | " + " | ".join(NAMES) + " |",
            "|---|" + "---|" * 7,
            _row("servo τ (ms)", 1e3 * np.array(f["drive"]["servo_tau"]), "{:.0f}"),
            _row("ζ of the spring mode", f["zeta"]),
            _row("ζ bound (explicit step)", f["zeta_cap"]),
            _row("spring damping (N·m·s/rad)", f["drive"]["spring_damping"]),
            _row("ℓ₂ / paper", f["l2_ratio"]),
            _row("ℓ∞ / paper", f["linf_ratio"]),
            _row("peak/RMS", f["peak"]),
            _row("peak/RMS / paper", np.array(f["peak"]) / PAPER_PEAK),
            _row("1e-7: ℓ₂ moved, median %", f["rounding"]["median_percent"]),
            _row("1e-7: ℓ₂ moved, max %", f["rounding"]["max_percent"]),
            _row("seeds 102-106: ℓ₂ / paper, median", f["other_seeds"]["l2_ratio_median"]),
            _row("seeds 102-106: peak/RMS, median", f["other_seeds"]["peak_median"]),
        ]
    return "\n".join(md) + "\n"


def write_assets(result: dict, chosen: str):
    for name, f in result["fits"].items():
        stem = "baxter_drive" if name == chosen else f"baxter_drive_{name}"
        spec = {
            "source": (
                f"scripts/calibrate_baxter.py, family {name!r} (fitted to the paper's PD "
                f"column only; benchmarks/results/{result['date']}-{result['device']}-"
                "calibrate_baxter.md)"
            ),
            "zeta": f["zeta"],
            "drive": {**f["drive"], "rate_limit": float("inf")},
        }
        path = ROOT / "assets" / f"{stem}.json"
        path.write_text(json.dumps(spec, indent=1).replace("Infinity", '"inf"') + "\n")
        print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    ap.add_argument("--noise", type=float, default=1e-7)
    ap.add_argument("--write", choices=list(FAMILIES), help="write assets/baxter_drive*.json")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    evaluate = Evaluator()
    fits = {}
    for family in args.families:
        f = fit(evaluate, family, args.rounds)
        drive = evaluate.drive(family, f["tau"], f["zeta"])
        norms = f["norms"]
        l2r, lir = norms["l2"] / PAPER_L2, norms["linf"] / PAPER_LINF
        band = rounding_band(evaluate, drive, args.noise)
        stability = evaluate.explicit_stability(drive)
        if stability >= 2.0:
            raise SystemExit(
                f"{family}: the fit's damping is unstable on the 1 ms step ({stability:.2f})"
            )
        fits[family] = {
            "drive": drive,
            "zeta": f["zeta"].tolist(),
            "loss": float(f["loss"].sum()),
            "loss_per_joint": f["loss"].tolist(),
            "l2": norms["l2"].tolist(),
            "linf": norms["linf"].tolist(),
            "peak": norms["peak"].tolist(),
            "l2_ratio": l2r.tolist(),
            "linf_ratio": lir.tolist(),
            "rounding": band,
            "explicit_stability": stability,
            "zeta_cap": evaluate.zeta_cap(family).tolist(),
            "other_seeds": other_seeds(evaluate, drive),
            "criteria_met": bool(
                np.all((l2r > 1 / 1.5) & (l2r < 1.5) & (lir > 1 / 1.5) & (lir < 1.5))
                and np.all(np.abs(norms["peak"] / PAPER_PEAK - 1) <= 0.25)
                and max(band["max_percent"]) <= 2.0
            ),
            "search": f["history"],
            "seconds": f["seconds"],
        }
        print(f"{family}: criteria met {fits[family]['criteria_met']}", flush=True)
    result = {
        **result_header("scripts/calibrate_baxter.py", argv),
        "protocol": "PD K1 = 0.2, K2 = 0.1, 100 Hz, baxter-exp1 reference (seed 101), 25 s",
        "physics": evaluate.plant.physics,
        "critical_damping": evaluate.critical.tolist(),
        "paper_pd": {"l2": PAPER_L2.tolist(), "linf": PAPER_LINF.tolist()},
        "fits": fits,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    md = markdown(result)
    write_result(args.out, "calibrate_baxter", result, md)
    print(md)
    if args.write:
        write_assets(result, args.write)


if __name__ == "__main__":
    main(sys.argv[1:])
