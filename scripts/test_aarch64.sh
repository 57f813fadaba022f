#!/usr/bin/env bash
# The aarch64 wheel, built here and used under emulation:
#   - it is cross-compiled as a release would be (`maturin build --zig`,
#     with zig from PyPI's ziglang) and is one abi3 manylinux2014 aarch64
#     wheel;
#   - it is installed, with numpy and the test tools as aarch64 wheels at the
#     lock's versions, next to Debian's arm64 CPython (its .debs unpacked
#     into a folder, not installed), and run by qemu-aarch64;
#   - there the module reports the NEON backend by default and the portable
#     one under SPHEREMAP_ISA=scalar, and the accuracy and special-case
#     tests pass (they run every mode on every instruction set the machine
#     offers, here scalar and neon, against the numpy and mpmath references;
#     all but the hypothesis searches, for time, unless
#     SPHEREMAP_AARCH64_HYPOTHESIS=1).
#
# Downloads are kept in .cache/aarch64 (gitignored): the Debian packages and
# their unpacked root, and the test tools' wheels per version of the lock.
#
# Called by scripts/test.sh, after it has set up .venv (which holds maturin);
# runs on its own too.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
LOCK=$ROOT/requirements/test-lock.txt
VENV=${SPHEREMAP_TEST_VENV:-.venv}
CACHE=$ROOT/.cache/aarch64
# Outside the lock, as in scripts/test_wheel.sh: only the wheel builds use it.
ZIGLANG="ziglang==0.17.1"
# Debian 12's CPython and the libraries its interpreter and standard
# library link against (apt-cache depends python3.11-minimal
# libpython3.11-stdlib), plus libstdc++ and libgcc for numpy's wheel.
PY_DEBS=(python3.11-minimal libpython3.11-minimal libpython3.11-stdlib libc6 libgcc-s1 libstdc++6
    zlib1g libexpat1 libffi8 libssl3 libbz2-1.0 liblzma5 libcrypt1 libuuid1 libncursesw6 libtinfo6
    libreadline8 libsqlite3-0 libdb5.3 libnsl2 libtirpc3)
TOOLS=(numpy pillow tqdm pytest hypothesis mpmath)

source scripts/debs.sh
need_debs "the aarch64 emulator" qemu-user

if [ "${SPHEREMAP_DEPS:-locked}" = newest ]; then PIN=(); KEY=newest; else PIN=(-c "$LOCK"); KEY=$(sha256sum "$LOCK" | cut -c1-12); fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The wheel. maturin finds zig as `python -m ziglang`, the venv's python.
"$VENV/bin/python" -m pip install -q "${PIN[@]}" maturin "$ZIGLANG"
rustup target list --installed 2>/dev/null | grep -q aarch64-unknown-linux-gnu \
    || rustup target add aarch64-unknown-linux-gnu
PATH="$(cd "$VENV/bin" && pwd):$PATH" "$VENV/bin/maturin" build --release --locked --quiet --zig \
    --target aarch64-unknown-linux-gnu --out "$work/dist" >/dev/null
shopt -s nullglob
wheels=("$work"/dist/*.whl)
if [ ${#wheels[@]} -ne 1 ]; then
    echo "aarch64 wheel test: expected one wheel, got ${#wheels[@]}" >&2
    exit 1
fi
wheel=${wheels[0]}
case "$(basename "$wheel")" in
    *-cp39-abi3-*manylinux2014_aarch64*) ;;
    *) echo "aarch64 wheel test: $(basename "$wheel") is not a cp39 abi3 manylinux2014 aarch64 wheel" >&2; exit 1 ;;
esac
echo "aarch64 wheel test: built $(basename "$wheel") ($(du -k "$wheel" | cut -f1) KiB)"

# Debian's arm64 CPython, unpacked once.
pyroot=$CACHE/root
if [ ! -x "$pyroot/usr/bin/python3.11" ]; then
    sudo=sudo
    [ "$(id -u)" = 0 ] && sudo=""
    if ! dpkg --print-foreign-architectures | grep -qx arm64; then
        echo "aarch64 wheel test: adding the arm64 architecture to apt, to download its CPython"
        $sudo dpkg --add-architecture arm64
        $sudo apt-get update -qq
    fi
    mkdir -p "$CACHE/debs" "$pyroot.partial"
    # apt warns that it downloads as root, unsandboxed; a failure (package
    # lists without arm64 yet) is retried once after an update.
    (cd "$CACHE/debs" && { apt-get download -qq "${PY_DEBS[@]/%/:arm64}" 2>/dev/null \
        || { $sudo apt-get update -qq && apt-get download -qq "${PY_DEBS[@]/%/:arm64}"; }; })
    for deb in "$CACHE"/debs/*.deb; do dpkg -x "$deb" "$pyroot.partial"; done
    rm -rf "$pyroot"
    mv "$pyroot.partial" "$pyroot"
fi

# The test tools as aarch64 wheels (numpy 2.3 on ships manylinux_2_28 ones;
# Debian 12 has glibc 2.36), once per lock.
site=$CACHE/site-$KEY
if [ ! -d "$site" ]; then
    "$VENV/bin/python" -m pip install -q "${PIN[@]}" --only-binary=:all: --python-version 3.11 \
        --implementation cp --abi cp311 --platform manylinux_2_28_aarch64 --platform manylinux2014_aarch64 \
        --target "$site.partial" "${TOOLS[@]}"
    mv "$site.partial" "$site"
fi
"$VENV/bin/python" -m pip install -q --no-deps --only-binary=:all: --platform manylinux2014_aarch64 \
    --target "$work/site" "$wheel"

cp -r "$ROOT/tests" "$work/tests"
# Only the unpacked root, the wheel and the tools: no host Python paths.
emulated() {
    (cd "$work" && env -u PYTHONHOME PYTHONNOUSERSITE=1 PYTHONPATH="$work/site:$site" \
        qemu-aarch64 -L "$pyroot" "$pyroot/usr/bin/python3.11" "$@")
}
emulated - "$work/site" <<'EOF'
import platform, sys
from pathlib import Path

import numpy as np
import spheremap
from spheremap import reference

site = Path(sys.argv[1]).resolve()
assert platform.machine() == "aarch64", platform.machine()
assert site in Path(spheremap.__file__).resolve().parents, spheremap.__file__
assert spheremap.supported_isas() == ["scalar", "neon"], spheremap.supported_isas()
assert spheremap.isa() == "neon", spheremap.isa()
rng = np.random.default_rng(7)
p = rng.normal(size=(1000, 3)).astype(np.float32) + np.float32([0, 0, -4])
n = rng.normal(size=(1000, 3)).astype(np.float32)
want = reference.sphere_texcoords(p.astype(np.float64), n.astype(np.float64))
err = np.abs(spheremap.sphere_texcoords(p, n) - want).max()
assert err < 4e-7, err
print(f"aarch64 wheel test: import smoke passed under qemu (isa {spheremap.isa()}, max error {err:.1e})")
EOF
# No binfmt handler is assumed, so the emulated Python cannot start itself
# as a subprocess: the forced choice is checked from here.
forced=$(SPHEREMAP_ISA=scalar emulated -c "import spheremap; print(spheremap.isa())")
if [ "$forced" != scalar ]; then
    echo "aarch64 wheel test: SPHEREMAP_ISA=scalar gave isa $forced" >&2
    exit 1
fi
# Every test here runs each mode on scalar and neon in turn. The twelve
# hypothesis searches are left out unless SPHEREMAP_AARCH64_HYPOTHESIS=1:
# under emulation they took 204 s on a loaded machine, twice the other 315
# tests together (99 s), whose fixed data sets and exhaustive binades cover
# the same ground; natively the main suite runs them.
select=(-k "not hypothesis")
[ "${SPHEREMAP_AARCH64_HYPOTHESIS:-0}" = 1 ] && select=()
emulated -m pytest -q -p no:cacheprovider "${select[@]}" tests/test_accuracy.py tests/test_special_cases.py
echo "aarch64 wheel test: the accuracy and special-case tests passed under qemu-aarch64 (scalar and neon)"
