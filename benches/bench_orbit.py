#!/usr/bin/env python3
"""The cost of a `spheremap turntable --orbit` frame, side by side with a plain turntable frame.

    python benches/bench_orbit.py [--frames 12] [--repeat 3] [--quick]

Frames are rendered in this process exactly as ``spheremap turntable``
renders them (its parser, scene, options and camera path, default
arguments: the knot in the built-in sky, 512x512, a 512 sphere map). An
orbit moves the camera, so every frame needs the world-fixed sky's sphere
map re-seen from a new place; a plain turntable turns the model and keeps
one map. Three contenders, interleaved repeat by repeat:

* ``turntable``: the plain turntable's frames;
* ``orbit``: the orbit's frames as the command makes them (what ships):
  the sky made once into a panorama whose pixels are half a central map
  texel apart (``sky._baked_sky``, what ``default_environment`` reads),
  every frame's sphere map resampled
  from it by the compiled resampler;
* ``orbit, sky function per map``: the same frames with the sky function
  itself as the world-fixed environment, so that every map evaluates it at
  each of its samples (numpy's filter to the last bit, 2.7 million
  directions a map).

Per frame: the fastest repeat's total over its frames, divided by the
frame count; making the scene is included, and the sky's panorama is
made in the first frame. Also timed alone: one orbit map from the panorama, the panorama
itself, one map from the sky function, compiled and by numpy.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from harness import interleaved, load_average, log, timed


def frames_time(argv, sky_function: bool = False) -> float:
    import spheremap
    from spheremap import cli, sky

    args = cli._parser().parse_args(["turntable", "-q"] + argv)
    sky._MAPS.clear()
    sky._SKY.clear()
    sky._BAKED.clear()  # a fresh sky: nothing made before the timed run
    start = time.perf_counter()
    scene = cli._scene(args)
    if sky_function:
        scene.envmap = spheremap.Environment.from_function(spheremap.default_sky)
    options = cli._render_options(args)
    cameras, transforms = cli._turntable_views(args, scene)
    for camera, transform in zip(cameras, transforms):
        scene.camera, scene.transform = camera, transform
        scene.render(args.size, **options)
    return time.perf_counter() - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="6 frames, 2 repeats")
    args = ap.parse_args(argv)
    if args.quick:
        args.frames, args.repeat = 6, 2
    import spheremap
    from spheremap import reference
    from spheremap.camera import look_at

    frames = ["--frames", str(args.frames)]
    contenders = {
        "turntable": lambda: frames_time(frames),
        "orbit": lambda: frames_time(frames + ["--orbit"]),
        "orbit, sky function per map": lambda: frames_time(frames + ["--orbit"], sky_function=True),
    }
    times = interleaved(contenders, args.repeat, progress=lambda done: log(f"repeat {done}/{args.repeat} done"))
    best = {name: min(t) for name, t in times.items()}

    from spheremap import sky as sky_module

    sky = spheremap.Environment.from_function(spheremap.default_sky)
    view = look_at([0.0, 0.9, 4.2], [0.0, 0.0, 0.0])
    start = time.perf_counter()
    sky_module._BAKED.clear()
    panorama = sky_module._baked_sky(512)
    made = time.perf_counter() - start
    panorama.sphere_map(512, eye_from_world=view, samples=3)  # its mip levels made and kept
    baked_map = timed(lambda: panorama.sphere_map(512, eye_from_world=look_at([0.0, 0.9, -4.2], [0.0, 0.0, 0.0]), samples=3))
    function_map = timed(lambda: sky.sphere_map(512, eye_from_world=view, samples=3))
    numpy_map = timed(lambda: reference.environment_sphere_map(sky, 512, eye_from_world=view, samples=3))

    load = load_average()
    plain = best["turntable"] / args.frames
    print(f"\n{args.frames} frames of `spheremap turntable` (512x512, knot, built-in sky, 512 map); isa "
          f"{spheremap.isa()}, {spheremap.get_num_threads()} threads, {os.cpu_count()} cores; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end; fastest of {args.repeat}\n")
    print("| contender | per frame (s) | vs turntable |")
    print("|---|---:|---:|")
    for name, t in best.items():
        print(f"| {name} | {t / args.frames:.3f} | {t / args.frames / plain:.2f}x |")
    print(f"\none orbit map (512, samples 3): {baked_map:.3f} s from the sky's panorama (made once in {made:.3f} s); "
          f"from the sky function {function_map:.3f} s compiled, {numpy_map:.3f} s by numpy; a plain frame {plain:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
