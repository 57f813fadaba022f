"""Refresh requirements/test-lock.txt, the pinned test and bench environment.

    python3 scripts/lock.py

It makes a throwaway virtual environment, installs the newest releases of
everything the test suite, the benches and the wheel build use (the
package's own dependencies and its extras, read from pyproject.toml, plus the
build backend and pip itself), and writes the exact versions it got as a pip
constraints file. The package itself is not built: only what it depends on.

The package's own dependencies stay ranges in pyproject.toml (it is a
library); only the environment that the tests and CI run in is pinned.
``scripts/test.sh`` installs through the lock; ``SPHEREMAP_DEPS=newest bash
scripts/test.sh`` runs the suite against the newest releases instead, which
is how a break from a new release is found before a user meets it. When that
passes, this script makes those versions the lock.

The lock is made on, and for, the Python that runs this script (the header
names it): markers in the package's ranges could resolve differently on
another version.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements" / "test-lock.txt"
# The extras whose tools the tests, the benches, the docs and the wheel build install.
EXTRAS = ("scene", "video", "dask", "test", "bench", "docs")


def requirements() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    reqs = list(project["project"]["dependencies"])
    for extra in EXTRAS:
        reqs += project["project"]["optional-dependencies"][extra]
    reqs += project["build-system"]["requires"]
    return sorted(set(reqs), key=str.lower)


def main() -> int:
    reqs = requirements()
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        pip = [str(venv / "bin" / "python"), "-m", "pip"]
        subprocess.run(pip + ["install", "-q", "--upgrade", "pip", "setuptools"], check=True)
        subprocess.run(pip + ["install", "-q", "--upgrade", *reqs], check=True)
        frozen = subprocess.run(pip + ["freeze", "--all"], check=True, capture_output=True, text=True).stdout
    pins = sorted((line for line in frozen.splitlines() if re.match(r"^[A-Za-z0-9_.\-]+==", line)),
                  key=str.lower)
    version = ".".join(map(str, sys.version_info[:3]))
    header = [
        "# The pinned test and bench environment, as pip constraints.",
        "# Made by `python3 scripts/lock.py` (do not edit by hand) from pyproject.toml's",
        f"# dependencies, the extras {', '.join(EXTRAS)}, the build backend and pip,",
        f"# on CPython {version} ({sys.platform}).",
        "# The ranges it was resolved from:",
        *(f"#   {r}" for r in reqs),
    ]
    LOCK.parent.mkdir(exist_ok=True)
    LOCK.write_text("\n".join(header + pins) + "\n")
    print(f"wrote {LOCK.relative_to(ROOT)}: {len(pins)} pins")
    return 0


if __name__ == "__main__":
    sys.exit(main())
