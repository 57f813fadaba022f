#!/usr/bin/env bash
# Build the documentation site and check it, offline:
#
#   bash scripts/docs.sh           build docs/_build/html, then check it
#   bash scripts/docs.sh --open    the same, then open it in a browser
#
# It installs the docs extra into .venv at the versions pinned in
# requirements/test-lock.txt (the package itself must be installed there
# already: scripts/test.sh or the README's pip line does that), builds with
# Sphinx with warnings as errors (-W --keep-going), which runs the gallery's
# examples (examples/), checks every internal link and image of the built
# HTML and that nothing loads from outside the site (docs/tools/check_site.py),
# and opens the index, the render reference page and the gallery in Debian's
# headless Chromium (installed here when missing) to check for console
# errors, unloaded images and untypeset math (docs/tools/browser_check.py).
# The browser's screenshots are kept in docs/_build/screenshots.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/debs.sh

VENV=${SPHEREMAP_TEST_VENV:-.venv}
LOCK=requirements/test-lock.txt
PIN=(-c "$LOCK")
[ "${SPHEREMAP_DEPS:-locked}" = newest ] && PIN=(--upgrade)
[ -x "$VENV/bin/python" ] || { echo "no $VENV: run scripts/test.sh, or the README's install, first" >&2; exit 2; }
"$VENV/bin/python" -c "import spheremap._core" 2>/dev/null \
    || { echo "spheremap is not installed in $VENV: run scripts/test.sh, or the README's install, first" >&2; exit 2; }
# The docs extra's tools only (the package is installed already; --no-deps
# would skip their own dependencies, so the extra is named through a file).
"$VENV/bin/python" - <<'PY' > "$VENV/docs-requirements.txt"
import sys, tomllib
print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["docs"]))
PY
"$VENV/bin/python" -m pip install -q "${PIN[@]}" -r "$VENV/docs-requirements.txt"

start=$(date +%s)
rm -rf docs/_build/html docs/_build/doctrees docs/auto_examples docs/api/generated docs/sg_execution_times.rst
SPHEREMAP_NUM_THREADS=${SPHEREMAP_NUM_THREADS:-2} MPLBACKEND=Agg \
    "$VENV/bin/python" -m sphinx -W --keep-going -q -b html -d docs/_build/doctrees docs docs/_build/html
built=$(date +%s)
echo "docs: built docs/_build/html in $((built - start)) s"
"$VENV/bin/python" docs/tools/check_site.py docs/_build/html

need_debs "a headless browser for the docs test" chromium chromium-driver
"$VENV/bin/python" docs/tools/browser_check.py docs/_build/html --screenshots docs/_build/screenshots
echo "docs: built and checked in $(($(date +%s) - start)) s"

if [ "${1:-}" = --open ]; then
    "$VENV/bin/python" -m webbrowser "file://$PWD/docs/_build/html/index.html"
fi
