"""The README's code runs as written, and its first lines are the set-up commands CI uses."""

import fnmatch
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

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


# a path under results/, benchmarks/results/ or studies/ in the prose (code blocks cut out);
# one after --out, --data, --keep or --compared is a command's argument, not a citation
CITED = re.compile(
    r"(?P<arg>--(?:out|data|keep|compared)\s+)?(?<![\w/.-])(?:\.\./)?"
    r"(?P<path>(?:benchmarks/results|results|studies)/[^\s`)\]'\",;]*)"
)


def test_the_records_the_readme_and_docs_cite_are_committed():
    try:
        listed = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    held = set(listed) | {str(p) for f in listed for p in Path(f).parents}
    cited, missing = 0, []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
        for m in CITED.finditer(text):
            path = m.group("path").split("#")[0].rstrip("/.:")
            if m.group("arg") or "<" in path or "NAME" in path:
                continue  # a command's output or a placeholder
            cited += 1
            if "*" in path:
                found = any(fnmatch.fnmatch(h, path) for h in held)
            else:
                found = path in held
            if not found:
                missing.append(f"{doc.name}: {path}")
    assert cited > 50  # the pattern finds the citations
    assert not missing, missing
