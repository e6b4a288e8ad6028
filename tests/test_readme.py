"""The README's code runs as written, and its first lines are the set-up commands CI uses."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_example_runs():
    block = re.search(r"## Use it from your own loop.*?```python\n(.*?)```", README, re.S).group(1)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert scope["theta_m"].shape == (7,)
    assert np.all(np.isfinite(np.asarray(scope["theta_m"])))


def test_ci_runs_the_readme_test_command():
    commands = re.search(r"```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(commands) == 2
    test_cmd = commands[1].split("&&")[-1].strip()
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_cmd in ci.splitlines()
    install = commands[0].split("&&")[2].strip()
    assert install in ci
