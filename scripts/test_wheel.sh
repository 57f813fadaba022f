#!/usr/bin/env bash
# The wheel is the product: build it as a release would, install it into a
# fresh virtual environment that has no Rust toolchain on its PATH and no
# source tree on its import path, and use it there:
#   - it is one abi3 manylinux2014 wheel (one file for every CPython from
#     3.9 on, glibc 2.17 or newer: maturin links it with zig, from PyPI's
#     ziglang, against that glibc's symbols instead of this machine's);
#   - the main job, `spheremap render`, writes a picture that is not blank;
#   - an import smoke test: the installed module, its instruction set, a
#     kernel call held to the numpy reference;
#   - the accuracy tests pass with the instruction set forced to SSE2, the
#     x86-64 baseline every machine has;
#   - the Mesa conformance tests pass with the PyOpenGL 3.1 line, while the
#     main suite runs them with the pinned (4.x) one, so both PyOpenGL
#     lines are held to the same harness.
#
# Called by scripts/test.sh, after it has set up .venv (which holds maturin);
# runs on its own too.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
LOCK=$ROOT/requirements/test-lock.txt
VENV=${SPHEREMAP_TEST_VENV:-.venv}
PY=${PYTHON:-python3}
# The older PyOpenGL line, against the lock's 4.x. 3.1.10 is its last release.
PYOPENGL_OTHER="PyOpenGL==3.1.10"
# Outside the lock: only the wheel builds use it (scripts/test_aarch64.sh too).
ZIGLANG="ziglang==0.17.1"

if [ "${SPHEREMAP_DEPS:-locked}" = newest ]; then PIN=(); else PIN=(-c "$LOCK"); fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$VENV/bin/python" -m pip install -q "${PIN[@]}" maturin "$ZIGLANG"
# maturin finds zig as `python -m ziglang`, with the venv's python.
PATH="$(cd "$VENV/bin" && pwd):$PATH" "$VENV/bin/maturin" build --release --locked --quiet --zig \
    --out "$work/dist" >/dev/null
shopt -s nullglob
wheels=("$work"/dist/*.whl)
if [ ${#wheels[@]} -ne 1 ]; then
    echo "wheel test: expected one wheel, got ${#wheels[@]}" >&2
    exit 1
fi
wheel=${wheels[0]}
case "$(basename "$wheel")" in
    *-cp39-abi3-*manylinux2014_x86_64*) ;;
    *) echo "wheel test: $(basename "$wheel") is not a cp39 abi3 manylinux2014 wheel" >&2; exit 1 ;;
esac
echo "wheel test: built $(basename "$wheel") ($(du -k "$wheel" | cut -f1) KiB)"

"$PY" -m venv "$work/venv"
# Only the new environment and the system's directories: no cargo, no rustc.
clean_path="$work/venv/bin:/usr/local/bin:/usr/bin:/bin"
for tool in cargo rustc rustup; do
    if PATH=$clean_path command -v "$tool" >/dev/null; then
        echo "wheel test: $tool is still on the clean PATH ($clean_path)" >&2
        exit 1
    fi
done
run() { (cd "$work" && env -u CARGO_HOME -u RUSTUP_HOME -u PYTHONPATH PATH="$clean_path" "$@"); }

run python -m pip install -q "${PIN[@]}" "$wheel" pytest hypothesis mpmath
# Outside the lock, which pins the other PyOpenGL line.
run python -m pip install -q "$PYOPENGL_OTHER"

run spheremap render -o "$work/render.png" >/dev/null
run python - "$work/render.png" "$work/venv" <<'EOF'
import sys
from pathlib import Path

import numpy as np
import spheremap
from spheremap import reference

picture, venv = Path(sys.argv[1]), Path(sys.argv[2]).resolve()
where = Path(spheremap.__file__).resolve()
assert venv in where.parents, f"spheremap imported from {where}, not from the wheel in {venv}"
image = spheremap.load_image(picture)
assert image.ndim == 3 and image.shape[2] == 3 and min(image.shape[:2]) >= 64, image.shape
assert image.std() > 10, "spheremap render wrote a blank picture"

rng = np.random.default_rng(7)
p = rng.normal(size=(1000, 3)).astype(np.float32) + np.float32([0, 0, -4])
n = rng.normal(size=(1000, 3)).astype(np.float32)
st = spheremap.sphere_texcoords(p, n)
err = np.abs(st - reference.sphere_texcoords(p.astype(np.float64), n.astype(np.float64))).max()
assert st.dtype == np.float32 and st.shape == (1000, 2) and err < 4e-7, err
print(f"wheel test: import smoke passed (isa {spheremap.isa()}, {spheremap.get_num_threads()} threads, "
      f"max error {err:.1e}), render {image.shape[1]}x{image.shape[0]}")
EOF

cp -r "$ROOT/tests" "$work/tests"
# -p no:cacheprovider: nothing written into the copied tests; the copy holds
# no pyproject.toml, so pytest's rootdir is the work folder, not the clone.
SPHEREMAP_ISA=sse2 run python -m pytest -q -p no:cacheprovider tests/test_accuracy.py tests/test_special_cases.py
SPHEREMAP_ISA=sse2 run python -c \
    "import spheremap; isa = spheremap.isa(); assert isa == 'sse2', isa; print('wheel test: the accuracy tests ran on', isa)"
run python -m pytest -q -p no:cacheprovider tests/test_mesa_conformance.py tests/test_render_mesa.py
run python -c "import OpenGL; print('wheel test: Mesa tests passed with PyOpenGL', OpenGL.__version__)"
