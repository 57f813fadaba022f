#!/usr/bin/env python3
"""The cost of a `spheremap turntable --orbit` frame, side by side with a plain turntable frame.

    python benches/bench_orbit.py [--frames 12] [--repeat 3] [--quick]

Frames are rendered in this process exactly as ``spheremap turntable``
renders them (its parser, scene, options and camera path, default
arguments: the knot in the built-in sky, 256x256 pictures, a 512 sphere
map). An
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
made in the first frame. Also timed alone: one orbit map from the panorama
(made afresh, and from the samples kept from an earlier view of the orbit),
the panorama itself, one map from the sky function, compiled and by numpy;
and one orbit's frames part by part (map, background, render call, the
rest), at the command's picture size and at 512x512.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from harness import interleaved, load_average, log, timed
import harness  # noqa: E402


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


def frame_parts(frames: int, extra: tuple = ()) -> list:
    """Each frame of a `turntable --orbit` run, as the command renders it, split into its
    parts (seconds): the whole frame, its sphere map, its background, the render call, and
    what is left (the map's texture, Python). The sky's panorama is made before frame 1."""
    from spheremap import cli, envmap, scene as scene_module, sky
    from spheremap.camera import look_at

    args = cli._parser().parse_args(["turntable", "-q", "--orbit", "--frames", str(frames), *extra])
    sky._MAPS.clear()
    scene = cli._scene(args)
    options = cli._render_options(args)
    cameras, transforms = cli._turntable_views(args, scene)
    panorama = sky._baked_sky(scene.envmap_size)
    # Two maps of an unrelated view, so that nothing an earlier orbit kept is reused.
    for _ in range(2):
        panorama.sphere_map(scene.envmap_size, eye_from_world=look_at([0.0, -3.0, 1.0], [0.0, 0.0, 0.0]))
    spent = {"map": 0.0, "background": 0.0, "render call": 0.0}

    def clocked(name, fn):
        def run(*a, **k):
            start = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - start
        return run

    saved = (envmap.Environment.sphere_map, scene_module.Scene.background, scene_module._rasterizer)
    envmap.Environment.sphere_map = clocked("map", saved[0])
    scene_module.Scene.background = clocked("background", saved[1])
    scene_module._rasterizer = clocked("render call", saved[2])
    rows = []
    try:
        for camera, transform in zip(cameras, transforms):
            scene.camera, scene.transform = camera, transform
            for k in spent:
                spent[k] = 0.0
            start = time.perf_counter()
            scene.render(args.size, **options)
            frame = time.perf_counter() - start
            rows.append({"frame": frame, **spent, "rest": frame - sum(spent.values())})
    finally:
        envmap.Environment.sphere_map, scene_module.Scene.background, scene_module._rasterizer = saved
    return rows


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
    # A view's first map lays its samples out; its second keeps them; an orbit's
    # later maps (views turned about the pole) read them turned.
    # Two maps of another view keep its samples, not those of `view`'s orbit
    # (which the frames above kept); `view`'s maps, each after one of the
    # other view, are then made afresh.
    other = look_at([0.0, -3.0, 1.0], [0.0, 0.0, 0.0])
    made_maps, reused_maps = [], []
    panorama.sphere_map(512, eye_from_world=other, samples=3)
    for k in range(3):
        panorama.sphere_map(512, eye_from_world=other, samples=3)
        made_maps.append(timed(lambda: panorama.sphere_map(512, eye_from_world=view, samples=3)))
    panorama.sphere_map(512, eye_from_world=view, samples=3)
    for k in range(5):
        turned = look_at([4.2 * math.sin(0.5 + k), 0.9, 4.2 * math.cos(0.5 + k)], [0.0, 0.0, 0.0])
        reused_maps.append(timed(lambda: panorama.sphere_map(512, eye_from_world=turned, samples=3)))
    baked_map, reused_map = min(made_maps), min(reused_maps)
    function_map = timed(lambda: sky.sphere_map(512, eye_from_world=view, samples=3))
    numpy_map = timed(lambda: reference.environment_sphere_map(sky, 512, eye_from_world=view, samples=3))

    load = load_average()
    plain = best["turntable"] / args.frames
    print(f"\n{args.frames} frames of `spheremap turntable` (256x256, knot, built-in sky, 512 map); isa "
          f"{spheremap.isa()}, {spheremap.get_num_threads()} threads, {os.cpu_count()} cores; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end; fastest of {args.repeat}\n")
    print("| contender | per frame (s) | vs turntable |")
    print("|---|---:|---:|")
    for name, t in best.items():
        print(f"| {name} | {t / args.frames:.3f} | {t / args.frames / plain:.2f}x |")
    print(f"\none orbit map (512, samples 3): {baked_map:.3f} s from the sky's panorama (made once in {made:.3f} s), "
          f"{reused_map:.3f} s from the samples kept from a view turned about the pole; "
          f"from the sky function {function_map:.3f} s compiled, {numpy_map:.3f} s by numpy; a plain frame {plain:.3f} s")

    # The frames of one orbit, part by part. Its first two maps lay their samples
    # out (the second keeps them); the later ones read the kept samples, turned.
    import statistics

    parts = ["frame", "map", "background", "render call", "rest"]
    count = max(args.frames, 6)
    print(f"\nOne orbit's frames part by part (ms; median over {args.repeat} runs of {count} frames; the "
          "command's 256x256 pictures, and 512x512):\n")
    print("| picture | frames | " + " | ".join(parts) + " | map / frame |")
    print("|---|---|" + "---:|" * (len(parts) + 1))
    for picture, extra in (("256x256", ()), ("512x512", ("--size", "512"))):
        runs = [frame_parts(count, extra) for _ in range(args.repeat)]
        for label, pick in (("1 (map laid out)", slice(0, 1)), ("2 (map laid out, kept)", slice(1, 2)),
                            ("3 on (map from the kept samples)", slice(2, None))):
            med = {p: statistics.median(r[p] for run in runs for r in run[pick]) for p in parts}
            print(f"| {picture} | {label} | " + " | ".join(f"{1e3 * med[p]:.1f}" for p in parts)
                  + f" | {med['map'] / med['frame']:.2f} |")
    return 0


def _isa() -> str:
    """The instruction set the results ran on, as the result file records it."""
    import spheremap

    return spheremap.isa()


if __name__ == "__main__":
    sys.exit(harness.run_recorded('orbit', 'Turntable orbits: the per-frame sphere map', main, isa=_isa))
