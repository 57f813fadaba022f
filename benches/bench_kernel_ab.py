"""Two builds of the kernels side by side in one process, for a loaded machine.

A build's figures move with the load of a shared machine by more than a
kernel change does, so this loads another build of ``spheremap._core`` (a
copy of its ``_core.abi3.so``) beside the installed one and times them in
interleaved rounds (C unit-normal loop, C textbook loop, then every build
and mode, then the next round). Each round gives every contender's ratio to
the unit-normal C loop of that round; the median ratio over the rounds is
printed with the best rate. The kernels are called through
``_core.sphere_texcoords`` (the binding, without the Python wrapper), on
``bench_texcoords.make_scene`` data, float32, eye space.

    cp python/spheremap/_core.abi3.so /tmp/before.so    # before the change
    ... rebuild ...
    python benches/bench_kernel_ab.py --other before=/tmp/before.so --size 1e4 --rounds 150
    python benches/bench_kernel_ab.py --isas avx512,avx2 --size 1e6 --rounds 30

``--isas`` times each build on the named instruction sets (default: the
dispatched one). ``--python`` adds the public ``spheremap.sphere_texcoords``
(the installed build), wrapper overhead included.
"""
from __future__ import annotations

import argparse
import ctypes
import importlib.machinery
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_texcoords as bt  # noqa: E402
from harness import interleaved_times, median_ratio  # noqa: E402
import harness  # noqa: E402

import spheremap  # noqa: E402
from spheremap import _core  # noqa: E402


def load_core(label: str, path: str):
    """Another build's extension module, under a name of its own."""
    name = f"_ab_{label}._core"  # the init function is found by the last part, _core
    loader = importlib.machinery.ExtensionFileLoader(name, path)
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", action="append", default=[], metavar="LABEL=PATH",
                    help="another build's _core.abi3.so (a copy: the same path twice is loaded once)")
    ap.add_argument("--size", type=float, default=1e4)
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--work", type=float, default=1e6, help="vertices per timed measurement (default 1e6)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--modes", default="exact,fast,approx")
    ap.add_argument("--isas", default="", help="comma list; empty: the dispatched instruction set")
    ap.add_argument("--python", action="store_true")
    args = ap.parse_args()

    cores = {"installed": _core}
    for item in args.other:
        label, path = item.split("=", 1)
        cores[label] = load_core(label, path)
    for c in cores.values():
        c.set_num_threads(args.threads)
    n_vert = int(args.size)
    pos, nrm = bt.make_scene(n_vert, 0)
    out = np.empty((n_vert, 2), np.float32)
    unit = bt.build_c("unit_normal.c", "unit_normal", bt.VEC_CFLAGS)
    textbook = bt.build_c("textbook.c", "textbook", bt.VEC_CFLAGS)
    c_args = (ctypes.c_void_p(pos.ctypes.data), ctypes.c_void_p(nrm.ctypes.data),
              ctypes.c_void_p(out.ctypes.data), ctypes.c_ssize_t(n_vert), ctypes.c_int(args.threads))
    cands = {"C unit-normal": lambda: unit.lib.kernel_run(*c_args),
             "C textbook": lambda: textbook.lib.kernel_run(*c_args)}
    isas = args.isas.split(",") if args.isas else [""]
    for mode in args.modes.split(","):
        for label, c in cores.items():
            for isa in isas:
                key = f"{label} {mode}" + (f" {isa}" if isa else "")
                cands[key] = (lambda c, m, i: lambda: c.sphere_texcoords(pos, nrm, out, m, None, None, i))(
                    c, mode, isa or None)
        if args.python:
            cands[f"py call {mode}"] = (lambda m: lambda: spheremap.sphere_texcoords(
                pos, nrm, precision=m, out=out))(mode)
    inner = max(1, int(args.work) // max(n_vert, 1))
    for fn in cands.values():
        fn()
    load0 = os.getloadavg()[0]
    times = interleaved_times(cands, args.rounds, per_sample=inner)  # seconds per call
    base = times["C unit-normal"]
    print(f"N={n_vert:,}, threads={args.threads}, {args.rounds} rounds, isa {spheremap.isa()}, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")
    print("| contender | best Mvert/s | median ratio to the unit-normal C loop |")
    print("|---|---|---|")
    for key, v in times.items():
        ratio = median_ratio(base, v)
        print(f"| {key} | {n_vert / min(v) / 1e6:.0f} | {ratio:.2f} |")


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('kernel_ab', 'The texgen kernel alone, interleaved against another build', main, isa=_isa))
