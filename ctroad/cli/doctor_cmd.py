"""`ctroad doctor`: check this machine for ctroad and do the once-per-machine work now.

It compiles the collision kernels into numba's cache (:mod:`ctroad.precompile`), so the
first ``ctroad launch`` / ``run`` / ``bench`` starts at once, and says what works here:
offscreen rendering, the video encoder, which planners and optional parts are installed
(with the command that installs each missing one). Exit code 0 when everything a run of
the pass test needs works, 1 when something does not (named on its line).
"""
from __future__ import annotations

import argparse
import importlib.util
import platform
import subprocess
import sys
import time
from importlib import metadata

#: A frame drawn offscreen in a process of its own: a broken GL stack may crash the
#: process that tries it, and a process with a GL context must not fork (the launcher).
_RENDER_PROBE = """
from ctroad.render.gl import offscreen, pyrender, release
import numpy as np, trimesh
scene = pyrender.Scene(bg_color=[0, 0, 0, 1])
scene.add(pyrender.Mesh.from_trimesh(trimesh.creation.box()), pose=np.eye(4))
camera = np.eye(4); camera[2, 3] = 3.0
scene.add(pyrender.PerspectiveCamera(yfov=1.0), pose=camera)
scene.add(pyrender.DirectionalLight(intensity=3.0), pose=camera)
r = offscreen(64, 48)
colour, _ = r.render(scene)
release(r)
print(int((colour.sum(axis=2) > 0).sum()))
"""

#: Optional parts beside the planners (the planners' line names theirs): the package
#: each needs, what it gives, how to install it.
_EXTRAS = (
    ("pybullet", "the deepmimic clip library and humanoid (captured motion)", "pip install -e '.[capture]'"),
    ("foxglove", "the Foxglove viewer (viewer:=foxglove)", "pip install -e '.[foxglove]'"),
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "doctor", help="check this machine and compile the kernels ahead of the first run",
        description="Compile the collision kernels into numba's cache (once per machine: a minute or two on "
                    "2 cores; what the first launch, run or bench would otherwise do), then check offscreen "
                    "rendering, the video encoder and the optional parts. Exit code 1 if something a run "
                    "needs does not work.")
    p.set_defaults(func=main)


def _line(name: str, ok: bool | None, text: str) -> None:
    mark = {True: "ok", False: "FAILED", None: "--"}[ok]
    print(f"{name:<10} {mark:<6} {text}", flush=True)


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "?"


#: How long a fresh process takes to load the kernels from the cache (what every node
#: and every run pays), measured in one.
_LOAD_PROBE = "from ctroad.precompile import load_kernels; print(load_kernels())"


def _kernels() -> bool:
    from ctroad.precompile import cache_place, ensure_compiled, kernels

    report = ensure_compiled(who="ctroad doctor")
    every = kernels()
    where = cache_place(every)
    if not where:
        _line("kernels", False, "numba finds no writable folder for its cache: every process compiles the "
                                "kernels (set NUMBA_CACHE_DIR to a writable folder)")
        return False
    if report.still_missing:
        _line("kernels", False, f"not cached under {where}: {', '.join(report.still_missing)}")
        return False
    p = subprocess.run([sys.executable, "-c", _LOAD_PROBE], capture_output=True, text=True, timeout=300)
    load = f"a process loads them in {float(p.stdout.split()[-1]):.1f} s" if p.returncode == 0 else \
        f"loading them in a fresh process failed: {(p.stderr.strip().splitlines() or ['?'])[-1]}"
    done = f"compiled now ({report.seconds:.0f} s) and cached" if report.compiled else "cached"
    _line("kernels", p.returncode == 0, f"{len(every)} {done} under {where}; {load}")
    return p.returncode == 0


def _rendering() -> bool:
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", _RENDER_PROBE], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        _line("render", False, "offscreen rendering did not draw a frame within 120 s")
        return False
    lit = p.stdout.strip().splitlines()[-1:] if p.returncode == 0 else []
    if not lit or not lit[0].isdigit() or int(lit[0]) == 0:
        last = (p.stderr.strip().splitlines() or ["drew nothing"])[-1]
        _line("render", False, f"offscreen rendering (EGL) fails: {last}")
        return False
    _line("render", True, f"offscreen (EGL, pyrender {_version('pyrender')}): a frame in "
                          f"{time.perf_counter() - t0:.1f} s, in a fresh process")
    return True


def _video() -> bool:
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        _line("video", False, f"no ffmpeg for video.mp4: {exc}")
        return False
    _line("video", True, f"ffmpeg {exe}")
    return True


def _planners() -> None:
    from ctroad.planning import registry

    missing = registry.unavailable()
    _line("planners", True, ", ".join(registry.usable()))
    for name, hint in sorted(missing.items()):
        _line("", None, f"{name}: not installed ({hint})")


def _extras() -> None:
    for module, what, hint in _EXTRAS:
        if importlib.util.find_spec(module) is None:
            _line("optional", None, f"{what}: not installed ({hint})")
        else:
            _line("optional", True, f"{what}: {module} {_version({'foxglove': 'foxglove-sdk'}.get(module, module))}")


def main(args: argparse.Namespace) -> int:
    from ctroad import __version__

    _line("ctroad", True, f"{__version__} on Python {platform.python_version()} ({sys.executable})")
    ok = _kernels()
    ok = _rendering() and ok
    ok = _video() and ok
    _planners()
    _extras()
    print("ready: `ctroad launch launch/scene_c.yaml` starts at once" if ok else
          "not ready: see the FAILED lines above", flush=True)
    return 0 if ok else 1
