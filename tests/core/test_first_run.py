"""The first run on a machine: what the kernels' compile says and shows, and `ctroad doctor`.

A whole cold compile takes a minute or two here, so the cold machine is numba's cache
folder (NUMBA_CACHE_DIR) holding every kernel the warm cache has but the root's timing
(two small kernels): the same path, the compile of a few seconds.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ctroad import precompile

COLD = ("root_timing._interp", "root_timing.time_profile")


def _run(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "ctroad.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def _cache_dirs(env) -> dict[str, str]:
    """Where each kernel's cache is under `env` (NUMBA_CACHE_DIR mirrors the source tree)."""
    code = ("import json; from ctroad.precompile import kernels; "
            "print(json.dumps({k.name: str(k.cache_dir) for k in kernels()}))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return json.loads(p.stdout)


def _cold(tmp_path) -> dict:
    """An environment whose numba cache holds every kernel but those of COLD."""
    precompile.load_kernels()           # the warm cache (the suite compiles it on first use)
    assert precompile.missing() == []
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    warm = {k.name: k.cache_dir for k in precompile.kernels()}
    for name, folder in _cache_dirs(env).items():
        if name in COLD:
            continue
        Path(folder).mkdir(parents=True, exist_ok=True)
        function = name.split(".", 1)[1]
        for f in warm[name].glob(f"*.{function}-*.nb*"):
            shutil.copy2(f, folder)
    return env


def test_a_cold_cache_is_said_and_shown_on_stderr_only_and_once(tmp_path):
    env = _cold(tmp_path)
    p = _run("run", "A", "--queue-size", "3", "--json", env=env)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)      # the JSON alone on stdout
    assert summary["passed"]
    assert "ctroad run: compiling the collision kernels for this machine (2 to compile" in p.stderr
    assert "kernels: 100%" in p.stderr and "2/2" in p.stderr
    assert "ctroad run: compiled 2 kernels in" in p.stderr
    again = _run("run", "A", "--queue-size", "3", "--json", env=env)
    assert again.returncode == 0 and "compiling" not in again.stderr
    assert json.loads(again.stdout)["keyframes_sha256"] == summary["keyframes_sha256"]


def test_launch_compiles_before_checking_the_graph(tmp_path):
    env = _cold(tmp_path)
    p = _run("launch", "--check", "launch/scene_c.yaml", env=env)
    assert p.returncode == 0, p.stderr
    assert "ctroad launch: compiling the collision kernels" in p.stderr and "kernels: 100%" in p.stderr
    assert "valid" in p.stdout
    demo = _run("launch", "--check", "launch/demo_graph.yaml", env=_cold(tmp_path / "demo"))
    assert demo.returncode == 0 and "compiling" not in demo.stderr   # no world, no kernels


def test_an_empty_cache_lacks_every_kernel_not_compiled_yet(tmp_path):
    """(A record's constructor is compiled, and cached, when its module is imported.)"""
    code = ("from ctroad.precompile import kernels, missing; "
            "print(len(missing()), len([k for k in kernels() if not k.dispatcher.signatures]))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    lacking, uncompiled = map(int, p.stdout.split())
    assert lacking == uncompiled >= len(precompile.kernels()) - 3 >= 15


def test_doctor_checks_the_machine():
    p = _run("doctor", timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    lines = {line.split()[0]: line for line in p.stdout.splitlines() if line.strip()}
    assert " ok " in lines["kernels"] and "cached" in lines["kernels"]
    assert " ok " in lines["render"] and " ok " in lines["video"]
    assert "ctroadmap" in lines["planners"]
    assert p.stdout.rstrip().endswith("starts at once")
