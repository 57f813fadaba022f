#!/usr/bin/env bash
# The whole test suite, Rust and Python, from a fresh clone on a fresh machine.
#
# It installs what the tests need and nothing by hand is assumed: Mesa's GL
# libraries (Debian packages, for the conformance tests against a real
# OpenGL), a virtual environment in .venv with the package built from this
# tree (editable, so the doctests of the source modules see the extension),
# then runs cargo's tests, pytest and the stub checker.
set -euo pipefail
cd "$(dirname "$0")/.."

need_pkgs=()
for pkg in libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "ok installed" || need_pkgs+=("$pkg")
done
if [ ${#need_pkgs[@]} -gt 0 ]; then
    echo "installing Mesa for the GL conformance tests: ${need_pkgs[*]}"
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_pkgs[@]}"
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"

cargo test --release --quiet
.venv/bin/python -m pytest -q "$@"
.venv/bin/python -m mypy.stubtest spheremap
