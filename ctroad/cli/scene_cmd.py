"""`ctroad scene`: generate scene files from seeded families, and check scene files.

    ctroad scene generate --list
    ctroad scene generate room --seed 4 --out room_4.yaml
    ctroad scene generate crowd-plaza --avatars 16 --seed 2 --out plaza.yaml
    ctroad scene check room_4.yaml
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ctroad import CtroadError

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(subparsers) -> None:
    p = subparsers.add_parser("scene", help="generate scene files from seeded families; check scene files",
                              description="Generate scene files from seeded families, or check a scene file "
                                          "(its fields, its start pose, and that the torso gets through).")
    verbs = p.add_subparsers(dest="scene_verb", metavar="ACTION")
    g = verbs.add_parser("generate", help="write a generated scene file",
                         description="Write the scene of FAMILY for --seed to --out, checked to let the torso "
                                     "through before it is written. The same family and seed give the same file.")
    g.add_argument("family", nargs="?", help="the family (see --list)")
    g.add_argument("--seed", type=int, default=0, help="the seed (an integer >= 0; default 0)")
    g.add_argument("--avatars", default=None, metavar="N",
                   help="a crowd family's avatars: an integer from 1 to 64 (default 8)")
    g.add_argument("--out", default=None, metavar="FILE",
                   help="the scene file to write (default FAMILY_SEED.yaml; a crowd's FAMILY_SEED_nN.yaml)")
    g.add_argument("--list", action="store_true", help="name the families and stop")
    g.set_defaults(func=generate_handler)
    c = verbs.add_parser("check", help="check scene files: fields, start pose, the torso's way through",
                         description="Load each scene file (every bad field is named), check its start pose is "
                                     "free and that the torso can walk from the start to the finish line.")
    c.add_argument("files", nargs="+", help="scene files (or A-D)")
    c.set_defaults(func=check_handler)
    p.set_defaults(func=lambda args: p.print_help() or 2)


def generate_handler(args: argparse.Namespace) -> int:
    from ctroad.cli.scene_check import torso_passes
    from ctroad.scene.crowd import DEFAULT_AVATARS, check_avatars, kind_of
    from ctroad.scene.generate import FAMILIES, generate

    if args.list:
        width = max(map(len, FAMILIES))
        for f in FAMILIES.values():
            print(f"{f.name:<{width}}  {f.summary}")
        return 0
    if not args.family:
        raise CtroadError("scene generate: name a family (ctroad scene generate --list names them)")
    avatars = None if args.avatars is None else check_avatars(args.avatars)
    crowd = args.family in FAMILIES and FAMILIES[args.family].crowd
    n = avatars or DEFAULT_AVATARS
    out = Path(args.out) if args.out else Path(f"{args.family}_{args.seed}{f'_n{n}' if crowd else ''}.yaml")
    path, draw = generate(args.family, args.seed, out, check=torso_passes, avatars=avatars)
    if crowd:
        kind = f" (crowd-{kind_of(args.seed)})" if args.family == "crowd" else ""
        print(f"{path}: {args.family}{kind} seed {args.seed}, {n} avatars (draw {draw}), every avatar's torso gets "
              f"through")
    else:
        print(f"{path}: {args.family} seed {args.seed} (draw {draw}), the torso gets through")
    return 0


def check_handler(args: argparse.Namespace) -> int:
    from ctroad.cli.scene_check import torso_passes
    from ctroad.datafile import DataFileError
    from ctroad.scene.model import resolve_scene

    bad = 0
    for name in args.files:
        try:
            why = torso_passes(resolve_scene(name))
        except DataFileError as exc:
            why = str(exc)
        print(f"{name}: {'ok, the torso gets through' if why is None else why}")
        bad += why is not None
    return 1 if bad else 0
