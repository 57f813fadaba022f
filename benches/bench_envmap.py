#!/usr/bin/env python3
"""Environment-map conversion: spheremap against FFmpeg's v360, side by side.

    python benches/bench_envmap.py [--width 2048] [--size 1024] [--repeat 5] [--quick]

``--quick``: a 1024x512 panorama to a 512 sphere map, three repeats.

What is timed, the contenders interleaved repeat by repeat so that load
from elsewhere on the machine hits them alike; the table gives each one's
fastest time and the median over the repeats of its ratio to FFmpeg's time
in the same repeat:

* ``ffmpeg v360``: the whole process ``ffmpeg -i pano.png -vf
  v360=input=e:output=ball:d_flip=1:interp=lanczos:w=N:h=N out.png`` (the
  GL sphere map, one lanczos sample per texel; imageio-ffmpeg's binary);
* ``spheremap envmap``: the whole process ``spheremap envmap pano.png
  out.png --size N`` at its default quality (``--samples 4``: 16 samples a
  texel in the interior, up to 64 x 4 toward the rim, each a trilinear read
  at the matching mip level), Python's start included (with its bytecode
  cached, in a directory of the bench's own, as an installed package has it;
  a first untimed run fills it);
* ``Environment.sphere_map``: the conversion alone, in this process (the
  compiled resampler), and the numpy resampler (``spheremap.reference``)
  once, for the speed-up and the agreement.

Agreement is the PSNR of the compiled map against the numpy one over the
texels inside the disk (peak 1). The panorama is made from a formula: a
smooth sky and ground with a checker of sharp edges, so that both
smoothness and aliasing show.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness import interleaved, load_average, log, median_ratio, processor, timed
import harness  # noqa: E402


def panorama(width: int) -> np.ndarray:
    import spheremap

    d = spheremap.equirect_directions(width)
    sky = 0.55 + 0.4 * d[..., 1:2] * np.array([0.3, 0.5, 1.0])
    lon = np.arctan2(d[..., 0], -d[..., 2])
    lat = np.arcsin(np.clip(d[..., 1], -1, 1))
    checker = ((np.floor(lon * 6 / np.pi) + np.floor(lat * 6 / np.pi)) % 2)[..., None]
    ground = 0.2 + 0.6 * checker * np.array([0.9, 0.85, 0.7])
    image = np.where(d[..., 1:2] > 0, sky, ground)
    return np.clip(image * 255 + 0.5, 0, 255).astype(np.uint8)


def disk_psnr(a: np.ndarray, b: np.ndarray) -> float:
    size = a.shape[0]
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    inside = np.hypot(c[None, :], c[:, None]) <= 1.0
    err = float(np.mean((a[inside].astype(np.float64) - b[inside].astype(np.float64)) ** 2))
    return float("inf") if err == 0 else 10 * np.log10(1.0 / err)


def timed_command(command, env=None) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{command[0]} failed: {done.stderr.strip()[-300:]}")
    return elapsed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=2048, help="panorama width (height is half)")
    ap.add_argument("--size", type=int, default=1024, help="sphere-map side")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.width, args.size, args.repeat = 1024, 512, 3

    import spheremap
    from spheremap import reference

    try:
        import imageio_ffmpeg

        ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:  # imageio-ffmpeg missing or without a binary
        ffmpeg = shutil.which("ffmpeg")
    script = Path(sys.executable).parent / "spheremap"
    spheremap_cmd = [str(script)] if script.exists() else [sys.executable, "-m", "spheremap.cli"]

    work = Path(tempfile.mkdtemp(prefix="bench_envmap_"))
    pano_path = work / "pano.png"
    pano = panorama(args.width)
    spheremap.save_image(pano_path, pano)
    n = args.size
    print(f"machine: {processor()}, {os.cpu_count()} cores; "
          f"spheremap isa {spheremap.isa()}, {spheremap.get_num_threads()} threads; "
          f"ffmpeg: {ffmpeg or 'not found'}", file=sys.stderr)

    env = spheremap.Environment.from_equirect(pano)
    # Bytecode cached as in an installed package, whatever this shell says.
    child_env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    child_env["PYTHONPYCACHEPREFIX"] = str(work / "pycache")
    envmap_cmd = spheremap_cmd + ["envmap", str(pano_path), str(work / "s.png"), "--size", str(n), "--quiet"]
    timed_command(envmap_cmd, env=child_env)
    contenders = {
        "spheremap envmap (process)": lambda: timed_command(envmap_cmd, env=child_env),
        "Environment.sphere_map (in process)": lambda: timed(lambda: env.sphere_map(n)),
        "from_equirect + sphere_map (in process)": lambda: timed(
            lambda: spheremap.Environment.from_equirect(pano).sphere_map(n)),
    }
    if ffmpeg:
        vf = f"v360=input=e:output=ball:d_flip=1:interp=lanczos:w={n}:h={n}"
        contenders["ffmpeg v360 (process)"] = lambda: timed_command(
            [ffmpeg, "-y", "-v", "error", "-i", str(pano_path), "-vf", vf, str(work / "f.png")])
    times = interleaved(contenders, args.repeat, progress=lambda done: log(f"repeat {done}/{args.repeat} done"))
    best = {name: min(t) for name, t in times.items()}
    on_ffmpeg = times.get("ffmpeg v360 (process)")

    compiled = env.sphere_map(n)
    start = time.perf_counter()
    numpy_map = reference.environment_sphere_map(env, n)
    numpy_time = time.perf_counter() - start
    psnr = disk_psnr(compiled, numpy_map)

    ref = best.get("ffmpeg v360 (process)")
    load = load_average()
    print(f"\n{args.width}x{args.width // 2} panorama to a {n}x{n} sphere map; isa {spheremap.isa()}, "
          f"{spheremap.get_num_threads()} threads, {os.cpu_count()} cores; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end; {args.repeat} repeats\n")
    print("| contender | fastest (s) | vs ffmpeg v360 (median of per-repeat ratios) |")
    print("|---|---:|---:|")
    for name, t in best.items():
        ratio = f"{median_ratio(times[name], on_ffmpeg):.2f}x" if on_ffmpeg else "n/a"
        print(f"| {name} | {t:.3f} | {ratio} |")
    ratio = f"{numpy_time / ref:.2f}x (against the fastest)" if ref else "n/a"
    print(f"| numpy resampler (reference, once) | {numpy_time:.3f} | {ratio} |")
    print(f"\ncompiled against numpy over the disk: {psnr:.1f} dB; compiled is "
          f"{numpy_time / best['Environment.sphere_map (in process)']:.1f}x faster than numpy")
    shutil.rmtree(work, ignore_errors=True)
    return 0


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('envmap', "Environment maps: spheremap envmap against FFmpeg's v360", main, isa=_isa))
