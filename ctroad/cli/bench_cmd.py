"""`ctroad bench`: planners side by side over scenes × |Q| × seeds (see ctroad.bench)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ctroad import CtroadError
from ctroad.params import Params

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="compare planners on the pass test: table, CSV and plots",
        description="Run the paper's pass test for every scene x |Q| x seed x planner (a process pool), "
                    "print a Markdown table and write table.md, runs.csv, cells.csv and PNG plots to --out "
                    "(and each run to runs.jsonl as it ends: --resume goes on from there).",
    )
    p.add_argument("--scenes", default="A,B,C,D", help="comma-separated scenes (default A,B,C,D)")
    p.add_argument("--families", default="", metavar="FAMILY:COUNT,...",
                   help="also generated scenes: COUNT of each FAMILY (seeds 0..COUNT-1, written to OUT/scenes), "
                        "reported per family (ctroad scene generate --list names them)")
    p.add_argument("--avatars", default="", metavar="N,...",
                   help="comma-separated avatar counts (1 to 64) of the crowd families in --families: COUNT scenes "
                        "of each count, a cell per count (default 8)")
    p.add_argument("--queues", default="5", help="comma-separated |Q| values (default 5)")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    p.add_argument("--planners", default="all",
                   help="comma-separated planner names, or 'all' for every installed one (default all)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter override for every run (repeatable), e.g. clip_library=deepmimic")
    p.add_argument("--jobs", "-j", type=int, default=2, help="worker processes (default 2; 1 = in process)")
    p.add_argument("--out", default="bench_out/planners", help="output folder (default bench_out/planners)")
    p.add_argument("--no-plots", action="store_true", help="write the table and the CSVs only (plots take seconds)")
    p.add_argument("--resume", action="store_true",
                   help="keep the runs already in OUT/runs.jsonl (each run is written there as it ends) and run "
                        "only the others: a grid stopped by Ctrl-C or a crash goes on where it was")
    p.set_defaults(func=main)


def _ints(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CtroadError(f"--{what} expects comma-separated integers, got {text!r}") from None
    if not values:
        raise CtroadError(f"--{what} is empty")
    return values


def _families(text: str) -> list[tuple[str, int]]:
    from ctroad.scene.generate import FAMILIES

    out = []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        family, _, count = item.partition(":")
        if family not in FAMILIES:
            raise CtroadError(f"--families: unknown family {family!r} (expected one of {', '.join(FAMILIES)})")
        try:
            n = int(count) if count else 10
        except ValueError:
            n = 0
        if n < 1:
            raise CtroadError(f"--families: expected FAMILY:COUNT with COUNT an integer >= 1, got {item!r}")
        out.append((family, n))
    return out


def _avatar_counts(text: str, families: list[tuple[str, int]]) -> list[int]:
    """The crowd families' avatar counts (--avatars), each checked."""
    from ctroad.scene.crowd import DEFAULT_AVATARS, check_avatars
    from ctroad.scene.generate import FAMILIES

    crowds = [f for f, _ in families if FAMILIES[f].crowd]
    if text.strip() and not crowds:
        raise CtroadError("--avatars: counts the avatars of crowd families, and --families names none "
                          f"(e.g. --families crowd:10; they are {', '.join(f for f in FAMILIES if FAMILIES[f].crowd)})")
    if not text.strip():
        return [DEFAULT_AVATARS]
    counts = [check_avatars(v) for v in text.split(",") if v.strip()]
    if not counts:
        raise CtroadError(f"--avatars expects comma-separated integers from 1 to 64, got {text!r}")
    return list(dict.fromkeys(counts))


def main(args: argparse.Namespace) -> int:
    from ctroad.bench.grid import aggregate, jobs_for, run_grid
    from ctroad.bench.journal import Journal
    from ctroad.bench.report import markdown, paper_rows, write_all
    from ctroad.planning import registry
    from ctroad.precompile import ensure_compiled
    from ctroad.progress import bar as progress_bar
    from ctroad.scene.model import load_scene

    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()]
    families = _families(args.families)
    if not scenes and not families:
        raise CtroadError("--scenes is empty")
    for scene in scenes:   # here, not in a worker: a usage error is one line and exit 2
        load_scene(scene)
    counts = _avatar_counts(args.avatars, families)
    labels = {}
    if families:
        from ctroad.cli.scene_check import torso_passes
        from ctroad.scene.generate import FAMILIES, generate

        folder = Path(args.out) / "scenes"
        for family, count in families:
            # A crowd family's scenes for each avatar count: its cells are per count.
            for n in counts if FAMILIES[family].crowd else [None]:
                for seed in range(count):
                    name = f"{family}_{seed}.yaml" if n is None else f"{family}_{seed}_n{n}.yaml"
                    path, _ = generate(family, seed, folder / name, check=torso_passes, avatars=n)
                    scenes.append(str(path))
                    labels[str(path)] = family
        print(f"ctroad bench: {len(labels)} generated scenes in {folder}", file=sys.stderr)
    queues = _ints(args.queues, "queues")
    seeds = _ints(args.seeds, "seeds")
    if min(queues) < 1:
        raise CtroadError(f"--queues must be >= 1, got {args.queues}")
    missing = registry.unavailable()
    if args.planners == "all":
        planners = registry.usable()
        for name, hint in sorted(missing.items()):
            print(f"ctroad bench: skipping {name} (not installed: {hint})", file=sys.stderr)
    else:
        planners = [p.strip() for p in args.planners.split(",") if p.strip()]
        for name in planners:
            registry.create(name)  # unknown or unavailable: the error says which and why
    overrides = " ".join(args.param)
    if overrides:   # checked here: a bad override is one line and exit 2, not a crash per worker
        from ctroad.session.world import avatar_skeleton, clip_library

        params = Params().with_overrides(overrides)
        clip_library(params, avatar_skeleton(params))
    jobs = jobs_for(scenes, queues, seeds, planners, labels, overrides)
    # Here, before the workers fork from this process: on a fresh machine each would
    # compile the kernels itself, at once, in silence.
    ensure_compiled(who="ctroad bench")
    with Journal(Path(args.out), resume=args.resume) as journal:
        kept = journal.rows_for(jobs)
        todo = journal.pending(jobs)
        if args.resume:
            print(f"ctroad bench: {len(kept)} of {len(jobs)} runs kept from {journal.path}", file=sys.stderr)
        bar = progress_bar(len(todo), "bench", unit="run")

        def done(job, row):
            journal.add(job, row)
            crowd = f" n{row['avatars']}" if row.get("avatars", 1) > 1 else ""
            bar.set_postfix_str(f"{row['planner']} {row['scene']}{crowd} |Q|={row['queue_size']} s{row['seed']}",
                                refresh=False)
            bar.update()

        try:
            with bar:
                fresh = dict(zip(todo, run_grid(todo, workers=args.jobs, on_done=done)))
        except KeyboardInterrupt:
            print(f"ctroad bench: stopped; {len(kept) + bar.n} of {len(jobs)} runs are in {journal.path} "
                  f"(the same command with --resume goes on from there)", file=sys.stderr)
            return 130
    rows = [kept[j] if j in kept else fresh[j] for j in jobs]
    cells = aggregate(rows)
    files = write_all(Path(args.out), rows, cells, plots=not args.no_plots)
    print(markdown(cells, paper_rows()))
    print(f"wrote {len(files)} files to {args.out}", file=sys.stderr)
    return 0
