"""`ctroad clips LIBRARY`: what a clip library gives each group, and how well its
captured motions retarget onto the avatar (see ctroad.motion.library)."""
from __future__ import annotations

import argparse

from ctroad.params import Params

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "clips", help="report a clip library: its clips per group and each motion's retargeting error",
        description="Load a clip library (a name in scenes/libraries, e.g. deepmimic, or a file), retarget its "
                    "motions onto the avatar and print which clips feed each group's activity graph, each "
                    "avatar joint's decomposition error (mean and max, rad) and the frames held at a limit.",
    )
    p.add_argument("library", help="'bundled', a library name (deepmimic) or a library file")
    p.add_argument("--skeleton", default="bundled", metavar="AVATAR",
                   help="the avatar to retarget onto (default: bundled; e.g. deepmimic_humanoid)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ctroad.session.world import avatar_skeleton, clip_library

    params = Params().with_overrides({"clip_library": args.library, "skeleton": args.skeleton})
    library = clip_library(params, avatar_skeleton(params))
    print(library.report())
    print(f"arm graph:   {', '.join(library.arm)}")
    print(f"waist graph: {', '.join(library.waist)}")
    swing = ", ".join(f"{arm} {clip.name} (phase {phase:g})" for arm, (clip, phase) in library.swing.items())
    print(f"arms' goal:  {swing}")
    print(f"legs:        {library.legs.name if library.legs is not None else 'the skeleton sinusoid'}")
    return 0
