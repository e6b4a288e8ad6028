"""Calibrate Baxter's drive on the paper's PD baseline, and only on it.

The paper's Table I PD column (K₁ = 0.2, K₂ = 0.1, 100 Hz, 2500 samples) is the one
measurement of the real arm we have. This script chooses the unpublished drive
parameters (``nacjax.plants.drive``: servo time constant, joint viscous
friction) so that the simulated PD baseline on the exp1 protocol (reference seed
101, 25 s) reproduces that column's ℓ₂ and ℓ∞ per joint. The adaptive controller
plays no part: its numbers on the calibrated plant are the prediction.

Fixed from the sources (``nacjax/plants/drive.py``): gravity compensation on
(``gravity_ff = 1``: Rethink's is always applied), no integral action and no
extra latency (neither is quantified anywhere), no rate limit (the paper's
commands are streamed; POSITION_MODE's 0.3 speed ratio would put e0 far above
the paper's error, see ``docs/design.md``).

Searched: ``servo_tau`` for the shoulder/elbow (s0-e1) and for the wrist (w0-w2),
and one viscous coefficient per joint, in rounds: every candidate of a round is
one rollout of one batch (all joints take the candidate's values), each joint
keeps the candidate that fits it best (the joints are weakly coupled), and the
combined choice is checked by a rollout of its own. The loss of a joint is
``log(ℓ₂/ℓ₂ᵖ)² + log(ℓ∞/ℓ∞ᵖ)²``.

    python benchmarks/calibrate_baxter.py [--rounds 3] [--write]

writes ``benchmarks/results/DATE-DEVICE-calibrate_baxter.{json,md}`` (the search,
the chosen values, the residual per joint) and, with ``--write``,
``assets/baxter_drive.json`` (what ``plants.baxter(drive='rethink')`` loads).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import nacjax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", str(ROOT / ".jax_cache"))
from nacjax import controllers, loops, plants, references  # noqa: E402
from nacjax.bench.timing import result_header, write_result  # noqa: E402
from nacjax.metrics import per_joint_norms  # noqa: E402

PAPER_PD_L2 = np.array([2.74, 1.81, 2.07, 2.60, 7.41, 5.95, 4.72])
PAPER_PD_LINF = np.array([0.089, 0.072, 0.071, 0.096, 0.253, 0.227, 0.187])
RPI_VISCOUS = np.array([7.0, 7.0, 5.0, 5.0, 3.0, 3.0, 3.0])  # N·m·s/rad, the RPI model
SHOULDER = np.array([1, 1, 1, 1, 0, 0, 0], bool)
BATCH = 20  # rollouts per compiled call
FIXED = {"gravity_ff": 1.0, "servo_ki": 0.0, "latency_steps": 0, "rate_limit": np.inf}


def _make_runner(plant, n_ticks: int):
    ctrl = controllers.make_controller(None, kind="pd", plant=plant)
    ref = references.random_sinusoids(
        101, np.asarray(plant.joint_range), freq_range=(0.1, 0.25), fill=0.4
    )
    gains = controllers.default_gains(7)  # the paper's K1 = 0.2, K2 = 0.1
    base = loops.make_inputs(plant, ref, gains)
    run = nacjax.jit(jax.vmap(loops.make_rollout(plant, ctrl, loops.LoopConfig(n_ticks))))

    def evaluate(candidates: list[dict]) -> list[dict]:
        n = len(candidates)
        if n > BATCH:
            raise ValueError(f"at most {BATCH} candidates per batch, got {n}")
        candidates = candidates + [candidates[-1]] * (BATCH - n)  # one compiled shape
        drives = [plants.drive(7, **FIXED, **c) for c in candidates]
        variations = [plants.nominal(plant, drive=d) for d in drives]
        inputs = jax.tree_util.tree_map(
            lambda *xs: jnp.stack(xs),
            *[base.replace(variation=v) for v in variations],
        )
        _, log = run(inputs)
        e = np.asarray(log.e, np.float64)
        out = []
        for i in range(n):
            norms = per_joint_norms(e[i])
            out.append({k: np.asarray(v) for k, v in norms.items()})
        return out

    return evaluate


def joint_loss(norms) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        l2 = np.log(norms["l2"] / PAPER_PD_L2)
        linf = np.log(norms["linf"] / PAPER_PD_LINF)
    loss = l2**2 + linf**2
    return np.where(np.isfinite(loss), loss, 1e6)


def candidate(tau_shoulder, tau_wrist, viscous) -> dict:
    tau = np.where(SHOULDER, tau_shoulder, tau_wrist)
    return {"servo_tau": tau.tolist(), "viscous": np.asarray(viscous).tolist()}


def calibrate(rounds: int, progress=print):
    plant = plants.baxter(control_dt=0.01)
    evaluate = _make_runner(plant, 2500)
    history = []
    # round 0: a grid of both time constants and one viscous scale of the RPI values
    taus = [0.005, 0.01, 0.015, 0.02, 0.03]
    scales = [0.0, 0.1, 0.3, 1.0]
    best_tau = np.zeros(7)
    best_visc = np.zeros(7)
    kept_loss = np.full(7, np.inf)
    kept = None
    grid = [(t, t, s) for t, s in itertools.product(taus, scales)]
    for r in range(rounds + 1):
        if r > 0:  # refine around the choice: each joint's viscous and its group's tau
            grid = []
            shrink = 1.0 / r  # finer steps each round
            for ft, fv in itertools.product([0.7, 1.0, 1.4, 2.0], [0.5, 0.75, 1.0, 1.5, 2.0]):
                grid.append((ft**shrink, ft**shrink, fv**shrink))
        cands = []
        for a, b, c in grid:
            if r == 0:
                cands.append(candidate(a, b, c * RPI_VISCOUS))
            else:
                tau = best_tau * a
                visc = np.where(best_visc > 0, best_visc * c, 0.05 * (c - 0.5))
                cands.append({"servo_tau": tau.tolist(), "viscous": visc.tolist()})
        t0 = time.perf_counter()
        results = evaluate(cands)
        losses = np.stack([joint_loss(n) for n in results])  # (candidates, joints)
        # the shoulder/elbow and wrist taus are shared within a group: pick the group's
        # tau by the group's summed loss, then each joint's viscous among those
        taus_c = np.array([c["servo_tau"] for c in cands])
        visc_c = np.array([c["viscous"] for c in cands])
        for group in (SHOULDER, ~SHOULDER):
            tau_values = np.unique(taus_c[:, group][:, 0])
            group_best = min(
                tau_values,
                key=lambda tv: sum(  # noqa: B023
                    losses[np.isclose(taus_c[:, group][:, 0], tv)][:, j].min()
                    for j in np.where(group)[0]
                ),
            )
            rows = np.isclose(taus_c[:, group][:, 0], group_best)
            for j in np.where(group)[0]:
                k = np.where(rows)[0][np.argmin(losses[rows, j])]
                best_tau[j] = taus_c[k, j]
                best_visc[j] = visc_c[k, j]
        trial = evaluate([{"servo_tau": best_tau.tolist(), "viscous": best_visc.tolist()}])[0]
        loss = joint_loss(trial)
        if loss.sum() < kept_loss.sum():  # keep a round's choice only if it fits better
            kept = (best_tau.copy(), best_visc.copy(), trial)
            kept_loss = loss
        else:
            best_tau, best_visc = kept[0].copy(), kept[1].copy()
            loss = kept_loss
        check = kept[2]
        history.append(
            {
                "round": r,
                "candidates": len(cands),
                "seconds": round(time.perf_counter() - t0, 1),
                "servo_tau": best_tau.tolist(),
                "viscous": best_visc.tolist(),
                "l2": trial["l2"].tolist(),
                "linf": trial["linf"].tolist(),
                "loss_per_joint": joint_loss(trial).tolist(),
                "kept": bool(np.array_equal(kept[2]["l2"], trial["l2"])),
            }
        )
        progress(
            f"round {r}: {len(cands)} rollouts, loss {joint_loss(trial).sum():.3f} (best {loss.sum():.3f}); tau "
            f"{np.round(best_tau * 1e3, 1).tolist()} ms, viscous {np.round(best_visc, 2).tolist()}"
        )
    return plant, best_tau, best_visc, check, kept_loss, history


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--write", action="store_true", help="write assets/baxter_drive.json")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args()
    t0 = time.perf_counter()
    _, tau, visc, norms, loss, history = calibrate(args.rounds)
    drive = {**FIXED, "servo_tau": tau.tolist(), "viscous": visc.tolist()}
    drive["rate_limit"] = "inf"
    ratio_l2 = norms["l2"] / PAPER_PD_L2
    ratio_linf = norms["linf"] / PAPER_PD_LINF
    result = {
        **result_header("benchmarks/calibrate_baxter.py", sys.argv[1:]),
        "protocol": "PD K1 = 0.2, K2 = 0.1, 100 Hz, baxter-exp1 reference (seed 101), 25 s",
        "fixed": {k: str(v) for k, v in FIXED.items()},
        "drive": drive,
        "paper_pd": {"l2": PAPER_PD_L2.tolist(), "linf": PAPER_PD_LINF.tolist()},
        "simulated_pd": {"l2": norms["l2"].tolist(), "linf": norms["linf"].tolist()},
        "ratio_to_paper": {"l2": ratio_l2.tolist(), "linf": ratio_linf.tolist()},
        "within_factor_2": bool(
            np.all((ratio_l2 > 0.5) & (ratio_l2 < 2) & (ratio_linf > 0.5) & (ratio_linf < 2))
        ),
        "search": history,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    names = ["s0", "s1", "e0", "e1", "w0", "w1", "w2"]
    md = [
        f"# Baxter drive calibrated on the paper's PD baseline ({result['date']}, {result['device']})",
        "",
        f"Command: `{result['command']}`; {result['protocol']}; {result['wall_s']} s.",
        "",
        "| joint | " + " | ".join(names) + " |",
        "|---|" + "---|" * 7,
        "| servo τ (ms) | " + " | ".join(f"{1e3 * x:.1f}" for x in tau) + " |",
        "| viscous (N·m·s/rad) | " + " | ".join(f"{x:.2f}" for x in visc) + " |",
        "| PD ℓ₂ paper | " + " | ".join(f"{x:.2f}" for x in PAPER_PD_L2) + " |",
        "| PD ℓ₂ simulated | " + " | ".join(f"{x:.2f}" for x in norms["l2"]) + " |",
        "| PD ℓ∞ paper | " + " | ".join(f"{x:.3f}" for x in PAPER_PD_LINF) + " |",
        "| PD ℓ∞ simulated | " + " | ".join(f"{x:.3f}" for x in norms["linf"]) + " |",
        "| ℓ₂ ratio | " + " | ".join(f"{x:.2f}" for x in ratio_l2) + " |",
        "| ℓ∞ ratio | " + " | ".join(f"{x:.2f}" for x in ratio_linf) + " |",
        "",
        f"Every joint within a factor of 2 of the paper: {result['within_factor_2']}.",
        f"Fixed: {result['fixed']}.",
    ]
    write_result(args.out, "calibrate_baxter", result, "\n".join(md) + "\n")
    print("\n".join(md))
    if args.write:
        spec = {
            "source": "benchmarks/calibrate_baxter.py (fitted to the paper's PD column only)",
            "drive": {**drive, "rate_limit": float("inf")},
        }
        path = ROOT / "assets" / "baxter_drive.json"
        path.write_text(json.dumps(spec, indent=1).replace("Infinity", '"inf"') + "\n")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
