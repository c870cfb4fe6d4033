"""Offscreen render cost per frame: 640x480 and 320x240, MSAA on and off, PBR and Lambert shading, side by side.

The Lambert renderers draw with the live view's lean forward pass; one more at
640x480 without MSAA draws with pyrender's own pass (the same pictures) for the ratio.

    .venv/bin/python benchmarks/render_bench.py [--frames 120] [--scene A]

Renders the frames of a canned pass through the scene (it collides, so red
variants and contact queries are exercised) with one renderer per
configuration, all open at once, interleaved frame by frame so that machine
noise hits every configuration alike. Times are of Renderer.render (posing,
contact query when colliding, GL draw, readback, overlay); encoding excluded.
llvmpipe uses every core unless LP_NUM_THREADS says otherwise.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ctroad.render.lean_pass import lean_forward_pass
from ctroad.render.scene_view import Renderer
from ctroad.scene.model import load_scene
from ctroad.sim.runner import run_pass_test


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120, help="frames timed per configuration")
    ap.add_argument("--scene", default="A")
    ap.add_argument("--shadows", action="store_true", help="also time shadows (MSAA off)")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    frames = run_pass_test(scene, 5, 0, "canned", keep_frames=True).frames
    frames = [frames[i % len(frames)] for i in range(args.frames)]
    # (width, height, msaa, shadows, shading, forward pass)
    configs = [(w, h, msaa, False, shading, "lean" if shading == "lambert" else "pyrender")
               for (w, h) in ((640, 480), (320, 240)) for msaa in (True, False) for shading in ("pbr", "lambert")]
    configs.append((640, 480, False, False, "lambert", "pyrender"))
    if args.shadows:
        configs.append((640, 480, False, True, "pbr", "pyrender"))
    renderers = {c: Renderer(scene, width=c[0], height=c[1], msaa=c[2], shadows=c[3], shading=c[4]).open()
                 for c in configs}
    for c, r in renderers.items():
        if c[4] == "lambert":
            lean_forward_pass(r._gl, c[5] == "lean")
    times = {c: [] for c in configs}
    try:
        for r in renderers.values():  # warm-up: context, shader compile, uploads
            r.render(frames[0])
        for f in frames:
            for c, r in renderers.items():
                t = time.perf_counter()
                r.render(f)
                times[c].append((time.perf_counter() - t) * 1e3)
    finally:
        for r in renderers.values():
            r.close()
    print(f"scene {scene.name}, {args.frames} frames per configuration, "
          f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')}, cpus={os.cpu_count()}")
    print(f"{'size':>9} {'msaa':>5} {'shadows':>7} {'shading':>8} {'pass':>9} {'median ms':>10} {'p99 ms':>8}")
    for c in configs:
        ms = np.array(times[c])
        print(f"{c[0]:>4}x{c[1]:<4} {'4x' if c[2] else 'off':>5} {'on' if c[3] else 'off':>7} {c[4]:>8} {c[5]:>9} "
              f"{np.median(ms):>10.1f} {np.percentile(ms, 99):>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
