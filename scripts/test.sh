#!/usr/bin/env bash
# The whole test suite, Rust and Python, from a fresh clone on a fresh machine.
#
# It installs what the tests need and nothing by hand is assumed: Mesa's GL
# libraries (Debian packages, for the conformance tests against a real
# OpenGL), a virtual environment in .venv with the package built from this
# tree (editable, so the doctests of the source modules see the extension)
# and the test tools at the versions pinned in requirements/test-lock.txt,
# then checks the Rust formatting (rustfmt.toml), runs cargo's tests (with
# the committed Cargo.lock), the same tests
# for aarch64 under qemu (its cross toolchain from Debian's packages),
# pytest, the stub checker, the wheel test (scripts/test_wheel.sh), the
# aarch64 wheel's accuracy tests under qemu (scripts/test_aarch64.sh) and the
# documentation site's build and checks (scripts/docs.sh).
#
#   bash scripts/test.sh                        the pinned environment (CI)
#   SPHEREMAP_DEPS=newest bash scripts/test.sh  the newest releases, in .venv-newest
#   python3 scripts/lock.py                     make the newest releases the pins
#
# Arguments are passed to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

source scripts/debs.sh
need_debs "Mesa for the GL conformance tests" libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri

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
# The suite's hypothesis examples are the same every run (tests/conftest.py); HYPOTHESIS_PROFILE=dev or long overrides.
export HYPOTHESIS_PROFILE=${HYPOTHESIS_PROFILE:-ci}

PY=${PYTHON:-python3}
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q "${BOOTSTRAP[@]}"
# The extension in Cargo.toml's [profile.ci] (release without fat LTO): the
# tests check results; the wheels below are built as a release is.
MATURIN_PEP517_ARGS="--profile ci" "$VENV/bin/python" -m pip install -q "${PIN[@]}" -e ".[test]"
echo "test environment ($VENV, ${SPHEREMAP_DEPS:-locked}):" \
    "$("$VENV/bin/python" -m pip freeze | grep -i -E '^(numpy|pillow|pyopengl|pytest|hypothesis|trimesh|mypy)==' | tr '\n' ' ')"

# The Rust sources as rustfmt leaves them (rustfmt.toml), where the
# toolchain has rustfmt; rustup's default profile does.
if cargo fmt --version >/dev/null 2>&1; then
    cargo fmt --check
else
    echo "cargo fmt --check skipped: this toolchain has no rustfmt (rustup component add rustfmt)"
fi
# Clippy with warnings as errors, with and without the bindings: the lint
# policy of rust/src/lib.rs (every unsafe block's SAFETY comment) enforced.
# Its incompatible_msrv lint reads Cargo.toml's rust-version and refuses any
# standard-library item stabilised after it: the honest check of that claim
# available offline (it does not cover language features; no older
# toolchain is installed to compile with).
cargo clippy --locked --quiet --all-targets -- -D warnings
cargo clippy --locked --quiet --all-targets --features python -- -D warnings
# Optimised once, in [profile.ci], for the tests and the benchmarks run as tests.
cargo test --profile ci --locked --quiet
# The Criterion benchmarks once each, as tests (benches/rust/criterion.rs).
cargo test --profile ci --locked --quiet --bench criterion
# aarch64 (NEON and the portable path): the Rust tests cross-compiled and
# run under qemu's user-mode emulation (Debian's qemu-user,
# gcc-aarch64-linux-gnu and the arm64 libc). In [profile.ci]: these check
# results, not speed.
need_debs "the aarch64 cross toolchain and emulator" qemu-user gcc-aarch64-linux-gnu libc6-dev-arm64-cross
rustup target list --installed 2>/dev/null | grep -q aarch64-unknown-linux-gnu \
    || rustup target add aarch64-unknown-linux-gnu
CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc \
CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu" \
    cargo test --profile ci --locked --quiet --target aarch64-unknown-linux-gnu
echo "aarch64: the Rust tests passed under qemu-aarch64"
# The rasterizer's property tests once more in a debug build: integer
# overflow checks and debug assertions on (its fixed-point arithmetic).
# Unoptimised, the SIMD kernels inlined into one entry function keep every
# vector temporary on the stack; 16 MiB test threads leave room for that.
RUST_MIN_STACK=16777216 cargo test --locked --quiet --test raster
bash scripts/test_wheel.sh
bash scripts/test_aarch64.sh
"$VENV/bin/python" -m mypy.stubtest spheremap
# The documentation site: built with warnings as errors (the gallery's
# examples run), its links checked, and looked at in headless Chromium.
bash scripts/docs.sh
# pytest last, so that its summary line is the run's closing line.
"$VENV/bin/python" -m pytest -q "$@"
