"""``nacjax bench --quick`` end to end on the CPU: every section it runs writes its
rows and the files; no performance target is asserted here (those live in the
benchmark results)."""

from __future__ import annotations

import json

from nacjax.cli import main as cli_main


def test_bench_quick_writes_its_tables(tmp_path, capsys):
    assert cli_main(["bench", "--quick", "--repeats", "1", "--out", str(tmp_path)]) == 0
    (result,) = tmp_path.glob("*-bench.json")
    r = json.loads(result.read_text())
    assert "errors" not in r, r.get("errors")
    (row,) = r["rollouts"]
    assert row["workload"] == "learning" and row["batch"] == 1 and row["sim_s"] == 5.0
    assert row["env_steps_per_s"] > 0 and row["compile_s"] > 0
    kinds = {b["workload"] for b in r["baselines"]}
    assert kinds == {"mujoco-c+numpy-sequential", "mujoco-c+numpy-threaded"}
    assert all(b["env_steps_per_s"] > 0 for b in r["baselines"])
    assert "one rollout: nacjax time / sequential time" in r["ratios"]
    assert r["slow_update"]["run_s"] > 0 and r["training"]["s_per_epoch"] > 0
    md = (tmp_path / result.name.replace(".json", ".md")).read_text()
    assert "| learning | 1 |" in md and "mujoco-c+numpy-sequential" in md
    assert any(p.suffix == ".png" for p in tmp_path.iterdir())
    assert "mujoco-c+numpy-threaded" in capsys.readouterr().out
