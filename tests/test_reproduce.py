"""``scripts/reproduce.py``'s verdicts: a committed folder against metrics changed by a
known relative amount, with no run (``--compared``)."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)

FOLDER = "pendulum-friction"


def _kept(tmp_path, scale: float) -> Path:
    """The committed metrics with one window's Frobenius norm of system I times ``scale``."""
    metrics = json.loads((ROOT / "results" / FOLDER / "metrics.json").read_text())
    metrics["systems"]["I"]["frobenius"][2] *= scale
    kept = tmp_path / f"kept-{scale}"
    kept.mkdir()
    (kept / f"{FOLDER}.json").write_text(json.dumps(metrics))
    (kept / "machine.json").write_text(json.dumps({"machine": "a test machine (avx2), 2 CPUs"}))
    return kept


def _verdict(tmp_path, scale: float, *band: str) -> tuple[int, dict]:
    out = tmp_path / f"out-{scale}"
    args = ["--out", str(out), "--only", FOLDER, "--compared", str(_kept(tmp_path, scale))]
    status = reproduce.main([*args, *band])
    (row,) = json.loads((out / "reproduce.json").read_text())["rows"]
    return status, row


@pytest.mark.parametrize(
    "scale, band, verdict, status",
    [
        (1.0, [], "identical", 0),
        (1 + 5e-4, [], "within", 0),  # the largest spread measured across instruction sets
        (1 + 1e-2, [], "outside", 1),  # the ideal plant's smallest change is 5 %
        (1 + 1e-2, ["--band", "0.02"], "within", 0),
    ],
)
def test_a_difference_is_judged_against_the_band(
    tmp_path, monkeypatch, scale, band, verdict, status
):
    # the command would make full float32 this process's default: not the suite's
    monkeypatch.setattr(reproduce, "full_float32_by_default", lambda: "as the suite runs")
    got_status, row = _verdict(tmp_path, scale, *band)
    assert (row["verdict"], got_status) == (verdict, status)
    assert row["max_rel_diff_error_norms"] == pytest.approx((scale - 1) / scale, rel=1e-6)
    assert (
        row["where"] is None if scale == 1.0 else row["where"].startswith("systems.I.frobenius[2]")
    )
    # the instruction sets: the folder's recorded machine and the kept run's
    recorded = json.loads((ROOT / "results" / FOLDER / "config.json").read_text())["machine"]
    assert row["recorded_isa"] == reproduce.isa(recorded) != "not recorded"
    assert row["ran_isa"] == "avx2"


def test_isa_names_the_vector_extensions():
    assert reproduce.isa("AMD EPYC (avx512f), 2 CPUs") == "avx512f"
    assert reproduce.isa("Intel(R) Xeon(R) Processor (avx2), 16 CPUs") == "avx2"
    assert reproduce.isa(None) == "not recorded"


def test_a_folder_band_needs_its_measurement(tmp_path):
    assert reproduce.band_of(tmp_path, 1e-3) == (1e-3, "--band")
    (tmp_path / "band.json").write_text(json.dumps({"band": 0.01}))
    with pytest.raises(SystemExit, match="measured"):
        reproduce.band_of(tmp_path, 1e-3)
    record = "benchmarks/results/2026-12-24-cpu-2core-reproduce/reproduce-base-aac74bb.md"
    (tmp_path / "band.json").write_text(json.dumps({"band": 0.01, "measured": record}))
    assert reproduce.band_of(tmp_path, 1e-3) == (0.01, record)
