"""Arms nacjax has never seen, through the README's own-robot commands: for each arm in
``arms/``, ``nacjax train --model ARM`` (its defaults for a model of one's own), then
``nacjax experiment baxter-exp1 --model ARM --network NET`` in the form the run picks for
the arm and in the other one (``--set controller.form=paper|desired``). Where the run's
sampled-loop check refuses the control rate before compiling, its message is recorded
and the run repeated at the rate it names. The data sets are not kept (``nacjax train``
regenerates them from the seed).

``--diagnose ARM`` runs, on that arm's trained network, the variants that say which part
holds the paper's form back there: the exact model and the network with the law off,
and both at 1 kHz (``diagnose-ARM.json``).

    python studies/own_robots/own_robots.py --out studies/own_robots/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from nacjax import experiments, runs, training

ARMS = Path(__file__).parent / "arms"


def one_arm(arm: Path, out: Path) -> dict:
    net = out / arm.stem / "train"
    report = training.train_plant(
        net, model=arm, position_feature=True, progress=False, resume=net.exists()
    )
    (net / "dataset.npz").unlink(missing_ok=True)
    row = {
        "arm": arm.name,
        "train_s": report.get("train_seconds", 0.0) + report.get("collect_seconds", 0.0),
        "epochs": report["epochs"],
        "test_normalised_error": report["test"]["normalised_error_per_joint"],
        "feedforward_ratio_max": report["feedforward"]["ratio_max"],
        "default_form": experiments.get_config("baxter-exp1", model=arm).controller.form,
    }
    for form in ("paper", "desired"):
        row[form] = exp1(arm, net / "network", out / arm.stem / f"exp1-{form}", form)
    return row


def exp1(arm: Path, network: Path, out: Path, form: str) -> dict:
    overrides, row = {"controller.form": form}, {}
    for _ in range(2):
        try:
            metrics = experiments.run_experiment(
                "baxter-exp1",
                out,
                overrides,
                progress=False,
                model=arm,
                network=network,
                force=True,
            ).metrics
            break
        except experiments.ConfigError as err:
            row["refused"] = str(err)
            rate = re.search(r"run\.control_hz=([0-9.]+)", str(err))
            if rate is None:
                return row
            overrides["run.control_hz"] = float(rate.group(1))
    c = metrics["controllers"]
    row |= {
        "control_hz": overrides.get("run.control_hz", 100.0),
        "improvement_l2": metrics["improvement_percent"]["l2"],
        "exact_improvement_l2": metrics["improvement_percent"].get("exact_l2"),
        "more_seeds_median": (metrics["more_seeds"] or {}).get("l2_improvement_spread"),
        "pd_l2": c["pd"]["l2"],
        "adaptive_l2": c["adaptive"]["l2"],
        "torque_limited_fraction": c["adaptive"].get("torque_limited_fraction"),
        "warnings": metrics.get("warnings", []),
    }
    return row


DIAGNOSE = {
    "exact, law off": {"controller.network": "exact", "law.adapt_on_s": float("inf")},
    "network, law off": {"law.adapt_on_s": float("inf")},
    "network and exact, 1 kHz": {"run.control_hz": 1000.0},
}


def diagnose(arm: Path, out: Path) -> dict:
    network = out / arm.stem / "train" / "network"
    rows = {}
    for name, fields in DIAGNOSE.items():
        m = experiments.run_experiment(
            "baxter-exp1",
            out / arm.stem / f"diagnose-{name.replace(' ', '').replace(',', '-')}",
            {"controller.form": "paper", **fields},
            progress=False,
            model=arm,
            network=network,
            force=True,
        ).metrics
        rows[name] = m["improvement_percent"]
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--arms", nargs="*", help="arm file stems (default: every one in arms/)")
    p.add_argument("--diagnose", help="an arm file stem whose network is already trained")
    args = p.parse_args()
    if args.diagnose:
        rows = diagnose(ARMS / f"{args.diagnose}.xml", args.out)
        text = json.dumps({"arm": args.diagnose, "paper_form": rows, **runs.provenance()}, indent=1)
        (args.out / f"diagnose-{args.diagnose}.json").write_text(text)
        print(text)
        return 0
    arms = sorted(ARMS.glob("*.xml"))
    if args.arms:
        arms = [a for a in arms if a.stem in args.arms]
    rows = []
    for arm in arms:
        rows.append(one_arm(arm, args.out))
        print(json.dumps(rows[-1]), flush=True)
        (args.out / "own_robots.json").write_text(
            json.dumps({"rows": rows, **runs.provenance()}, indent=1)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
