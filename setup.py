"""What pyproject.toml cannot say: the packages, found (every package under
``nacjax/``, and ``assets/`` as ``nacjax.assets``), and a Python version check ahead
of the build: pip resolves the dependencies of a local project before it reads
``requires-python``, so on an older Python it would report a dependency it cannot
find instead of the version it needs."""

import sys

from setuptools import find_packages, setup

if sys.version_info < (3, 11):  # noqa: UP036  (the check is the point)
    raise SystemExit(
        f"nacjax needs Python >= 3.11 (this is {sys.version.split()[0]}); "
        "make the virtual environment with python3.11 or newer"
    )
setup(packages=[*find_packages(include=["nacjax", "nacjax.*"]), "nacjax.assets"])
