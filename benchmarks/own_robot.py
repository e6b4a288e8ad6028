"""Baxter's Experiment I on an arm nacjax has never seen: the two-link arm of
``tests/models.py``, its network trained by ``nacjax train --model`` with the
position feature, PD against the adaptive controller with the default gains for a
model of one's own, then with smaller adaptation gains (does ``P`` hold it back?),
then the exact inverse model in the network's place (``benchmarks/oracle_exp1.py``:
does the network hold it back?) at the paper's 100 Hz and at 500 Hz (the rate?).

    python benchmarks/own_robot.py [--out DIR]   # ~5 min on 2 CPU cores

Writes ``DIR/report.md`` and ``DIR/report.json`` (default
``benchmarks/results/<date>-<device>-own-robot/``); the data, network and runs go
to a temporary folder.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

sys.path.insert(0, str(ROOT / "benchmarks"))

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
from models import TWO_LINK  # noqa: E402
from oracle_exp1 import OracleExp1, _l2  # noqa: E402

from nacjax import training  # noqa: E402
from nacjax.bench.timing import device_name  # noqa: E402
from nacjax.experiments import get_config, run_experiment, with_overrides  # noqa: E402
from nacjax.experiments.program import run_configs  # noqa: E402
from nacjax.storage import machine, write_text_atomic  # noqa: E402

P_VALUES = (None, 1e-5, 1e-6)  # None: the scenario's default (1e-4)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    date = datetime.date.today().isoformat()
    out = args.out or ROOT / "benchmarks" / "results" / f"{date}-{device_name()}-own-robot"
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="nacjax-own-robot-"))  # data, network, runs
    model = work / "arm.xml"
    model.write_text(TWO_LINK)
    t0 = time.perf_counter()
    report = training.train_plant(work / "net", model=model, position_feature=True, progress=False)
    train_s = time.perf_counter() - t0
    rows = []
    for P in P_VALUES:
        overrides = {} if P is None else {"law.P": P}
        m = run_experiment(
            "baxter-exp1",
            work / f"exp1-P{P or 'default'}",
            overrides,
            progress=False,
            model=model,
            network=work / "net",
        )
        c = m["controllers"]
        rows.append(
            {
                "P": P or 1e-4,
                "pd_l2": c["pd"]["l2"],
                "pd_linf": c["pd"]["linf"],
                "adaptive_l2": c["adaptive"]["l2"],
                "improvement_l2_percent": m["improvement_percent"]["l2"],
                "pd_saturated": c["pd"]["saturated_fraction"],
                "adaptive_saturated": c["adaptive"]["saturated_fraction"],
                "warnings": m.get("warnings", []),
            }
        )
    # the exact inverse model in the network's place, and the control rate
    oracle_rows = []
    for hz in (100.0, 500.0):
        base = get_config("baxter-exp1", {"run.control_hz": hz}, model=model, network=work / "net")
        row = {"control_hz": hz}
        for label, cfg in (
            ("pd", with_overrides(base, {"controller.kind": "pd"})),
            ("network", base),
            (
                "oracle",
                OracleExp1(**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)}),
            ),
        ):
            _, _, logs, _ = run_configs([cfg])
            row[label] = _l2(cfg, logs, 0).tolist()
        oracle_rows.append(row)
    result = {
        "date": date,
        "device": device_name(),
        "machine": machine(),
        "command": "python benchmarks/own_robot.py",
        "train_seconds": train_s,
        "test_normalised_error_per_joint": report["test"]["normalised_error_per_joint"],
        "rows": rows,
        "oracle_rows": oracle_rows,
    }
    write_text_atomic(out / "report.json", json.dumps(result, indent=1) + "\n")
    lines = [
        f"# baxter-exp1 on a two-link arm of one's own, {date}",
        "",
        f"Device: {device_name()} ({machine()}). Command: `python benchmarks/own_robot.py`.",
        "The arm: `tests/models.py` TWO_LINK; network: `nacjax train --model arm.xml "
        "--position-feature` (defaults otherwise), test error per joint "
        + ", ".join(f"{x:.3f}" for x in result["test_normalised_error_per_joint"])
        + f", {train_s:.0f} s. Gains: the defaults for a model of one's own (docs/experiments.md).",
        "",
        "| P | PD ℓ2 (j1, j2) | PD ℓ∞ | adaptive ℓ2 | ℓ2 improvement % | mean | PD / adaptive at a limit |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        imp = r["improvement_l2_percent"]
        lines.append(
            f"| {r['P']:g} | {r['pd_l2'][0]:.4f}, {r['pd_l2'][1]:.4f} | "
            f"{max(r['pd_linf']):.4f} | {r['adaptive_l2'][0]:.4f}, {r['adaptive_l2'][1]:.4f} | "
            f"{imp[0]:.1f}, {imp[1]:.1f} | {sum(imp) / len(imp):.1f} | "
            f"{100 * r['pd_saturated']:.0f} % / {100 * r['adaptive_saturated']:.0f} % |"
        )
    lines += [
        "",
        "The exact inverse model (`benchmarks/oracle_exp1.py`'s, N = 1) in the network's",
        "place, P = 1e-4, the same gains (capped for 100 Hz), 25 s; ℓ2 per joint (rad) and",
        "the improvement over PD at the same rate:",
        "",
        "| control rate | PD ℓ2 | network ℓ2 | exact model ℓ2 | network % | exact model % |",
        "|---|---|---|---|---|---|",
    ]
    for r in oracle_rows:
        pd, net, orc = (np.asarray(r[k]) for k in ("pd", "network", "oracle"))
        pct = lambda x, pd=pd: ", ".join(f"{v:.0f}" for v in 100 * (1 - x / pd))  # noqa: E731
        lines.append(
            f"| {r['control_hz']:g} Hz | {pd[0]:.3f}, {pd[1]:.3f} | {net[0]:.3f}, {net[1]:.3f} | "
            f"{orc[0]:.3f}, {orc[1]:.3f} | {pct(net)} | {pct(orc)} |"
        )
    lines += ["", "Warnings printed by the runs:", ""]
    lines += sorted({f"- {w}" for r in rows for w in r["warnings"]})
    write_text_atomic(out / "report.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
