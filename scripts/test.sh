#!/usr/bin/env bash
# The whole test suite, Rust and Python, from a fresh clone on a fresh machine.
#
# It installs what the tests need and nothing by hand is assumed: Mesa's GL
# libraries (Debian packages, for the conformance tests against a real
# OpenGL), a virtual environment in .venv with the package built from this
# tree (editable, so the doctests of the source modules see the extension)
# and the test tools at the versions pinned in requirements/test-lock.txt,
# then runs cargo's tests (with the committed Cargo.lock), pytest, the stub
# checker, and the wheel test (scripts/test_wheel.sh).
#
#   bash scripts/test.sh                        the pinned environment (CI)
#   SPHEREMAP_DEPS=newest bash scripts/test.sh  the newest releases, in .venv-newest
#   python3 scripts/lock.py                     make the newest releases the pins
#
# Arguments are passed to pytest.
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

LOCK=requirements/test-lock.txt
case "${SPHEREMAP_DEPS:-locked}" in
    locked)
        VENV=.venv
        # -c pins what is installed; --build-constraint pins the build
        # backend (maturin) in pip's isolated build environment too.
        PIN=(-c "$LOCK" --build-constraint "$LOCK")
        BOOTSTRAP=(-c "$LOCK" pip) ;;
    newest)
        VENV=.venv-newest
        PIN=(--upgrade --upgrade-strategy eager)
        BOOTSTRAP=(--upgrade pip) ;;
    *)
        echo "SPHEREMAP_DEPS must be 'locked' (the default) or 'newest', not '$SPHEREMAP_DEPS'" >&2
        exit 2 ;;
esac
export SPHEREMAP_TEST_VENV=$VENV

PY=${PYTHON:-python3}
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q "${BOOTSTRAP[@]}"
"$VENV/bin/python" -m pip install -q "${PIN[@]}" -e ".[test]"
echo "test environment ($VENV, ${SPHEREMAP_DEPS:-locked}):" \
    "$("$VENV/bin/python" -m pip freeze | grep -i -E '^(numpy|pillow|pyopengl|pytest|hypothesis|trimesh|mypy)==' | tr '\n' ' ')"

cargo test --release --locked --quiet
# The portable path must keep building for other architectures; only x86-64
# can run the tests here, so aarch64 is compiled (lib and tests), not run.
if rustup target list --installed 2>/dev/null | grep -q aarch64-unknown-linux-gnu \
    || rustup target add aarch64-unknown-linux-gnu >/dev/null 2>&1; then
    cargo check --locked --quiet --target aarch64-unknown-linux-gnu --tests
    echo "aarch64: the crate and its tests compile"
else
    echo "aarch64: target not installable here, cross-compile check not run"
fi
# The rasterizer's property tests once more in a debug build: integer
# overflow checks and debug assertions on (its fixed-point arithmetic).
# Unoptimised, the SIMD kernels inlined into one entry function keep every
# vector temporary on the stack; 16 MiB test threads leave room for that.
RUST_MIN_STACK=16777216 cargo test --locked --quiet --test raster
bash scripts/test_wheel.sh
"$VENV/bin/python" -m mypy.stubtest spheremap
# pytest last, so that its summary line is the run's closing line.
"$VENV/bin/python" -m pytest -q "$@"
