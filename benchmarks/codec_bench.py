"""The codec's cost per message, before and after value validation and the plain
wire form, side by side in one run.

"before" is messages/codec.py as of commit 2e9120b (arrays as msgpack extension 1,
type checks only), loaded from git into its own module; "after" is the current
codec (arrays as plain maps, every field's constraints checked). Typical pipeline
messages, median of repeats, µs per encode and per decode.

    python benchmarks/codec_bench.py [--n 20000] [--repeats 5] [--json FILE]
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import random
import statistics
import subprocess
import sys
import time
import types
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BEFORE = "2e9120b"


def old_codec() -> types.ModuleType:
    src = subprocess.run(["git", "-C", str(REPO), "show", f"{BEFORE}:messages/codec.py"],
                         capture_output=True, text=True, check=True).stdout
    mod = types.ModuleType("codec_before")
    sys.modules["codec_before"] = mod
    exec(compile(src, "codec_before.py", "exec"), mod.__dict__)
    return mod


def per_call_us(fn, arg, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        fn(arg)
    return (time.perf_counter() - t) / n * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="calls per measurement")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None, help="write the figures here")
    a = ap.parse_args()
    from ctroad.messages import avatar, codec
    from ctroad.messages.samples import valid_message
    old = old_codec()
    old._TYPES.update(codec.message_types())     # the same classes, coded the old way
    old.Message = codec.Message
    rng = random.Random(0)
    cases = {"Cmd": valid_message(avatar.Cmd, rng),
             "AvatarState": valid_message(avatar.AvatarState, rng),
             "PlanRequest": valid_message(avatar.PlanRequest, rng),
             "RootPlan": valid_message(avatar.RootPlan, rng),
             "GroupPlan": valid_message(avatar.GroupPlan, rng)}
    rows = []
    print(f"{'message':<12} {'bytes old/new':>14} {'encode µs old':>13} {'new':>6} {'decode µs old':>13} "
          f"{'new':>6} {'enc+dec ratio':>13}")
    for name, msg in cases.items():
        cls = type(msg)
        ob, nb = old.encode(msg), codec.encode(msg)
        assert codec.decode(ob, "/t", cls) is not None      # old bodies still read
        res = {"eo": [], "en": [], "do": [], "dn": []}
        for _ in range(a.repeats):                          # interleaved: the machine is noisy
            res["eo"].append(per_call_us(old.encode, msg, a.n))
            res["en"].append(per_call_us(codec.encode, msg, a.n))
            res["do"].append(per_call_us(lambda b: old.decode(b, "/t", cls), ob, a.n))
            res["dn"].append(per_call_us(lambda b: codec.decode(b, "/t", cls), nb, a.n))
        m = {k: statistics.median(v) for k, v in res.items()}
        ratio = (m["en"] + m["dn"]) / (m["eo"] + m["do"])
        rows.append({"message": name, "bytes_old": len(ob), "bytes_new": len(nb), **m, "ratio": ratio})
        print(f"{name:<12} {len(ob):>6}/{len(nb):<7} {m['eo']:>13.2f} {m['en']:>6.2f} {m['do']:>13.2f} "
              f"{m['dn']:>6.2f} {ratio:>13.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
