"""``nacjax demo``, the README's first command: its figures and numbers, end to end."""

import json

from nacjax.cli import main as cli_main


def test_demo_writes_its_figures_and_metrics(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli_main(["demo", "--out", str(out)]) == 0
    assert (out / "pendulum.png").stat().st_size > 0
    assert (out / "baxter_pd.png").stat().st_size > 0
    printed = capsys.readouterr().out
    metrics = json.loads(printed[: printed.rindex("}") + 1])
    p = metrics["pendulum"]
    # the true regressor with adaptation: V falls, the error goes; without, it stays
    assert p["V_end"] < p["V_start"]
    assert p["abs_error_last_5s"]["adaptation_on"] < p["abs_error_last_5s"]["adaptation_off"]
    assert f"{out}/" in printed
