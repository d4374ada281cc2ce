"""``quatrig retarget SRC --to TARGET -o OUT``: a motion on another skeleton.

Examples::

    quatrig retarget walk.bvh --to humanoid -o walk_h.bvh --show-map
    quatrig retarget dance.bvh --to character.glb -o dance.glb --map fixes.toml
    quatrig play walk.bvh walk_h.bvh            # side by side
"""

from __future__ import annotations

import os
import sys

from . import _args


def register(sub) -> None:
    p = sub.add_parser(
        "retarget",
        help="put a motion on another skeleton (CMU, Mixamo, Bandai-Namco, SMPL, Unreal ... names)",
        description="Retarget SRC onto the skeleton of TARGET (any file quatrig loads, or a built-in figure: "
        "humanoid, mixamo, unreal, smpl, unity, lafan1, bandai-namco, biped, rigify) with world-space rest "
        "alignment (A-pose and T-pose rests both work). Joints are matched automatically through canonical slots "
        "(hips, spine, neck, head, shoulders, arms, hands, legs, feet, toes); a TOML file (--map) overrides or "
        "completes that. The root moves by the ratio of leg lengths, feet kept on the ground, its path "
        "corrected while a foot is planted (--no-stance: not). OUT is never replaced without --force.",
    )
    p.add_argument("source", metavar="SRC", help="motion file to read (.bvh, .glb, .gltf, timeline .toml)")
    p.add_argument("--to", dest="target", metavar="TARGET", required=True,
                   help="skeleton to play it on: a file, or humanoid / mixamo / unreal / smpl / unity / lafan1 / "
                        "bandai-namco / biped / rigify")  # fmt: skip
    p.add_argument("-o", "--out", metavar="OUT", help="file to write (.bvh, .glb, .gltf)")
    p.add_argument("--map", metavar="MAP.toml", help='mapping file: [map] target joint = "source joint"')
    p.add_argument("--save-map", metavar="MAP.toml", help="write the mapping used as a mapping file to edit")
    p.add_argument("--show-map", action="store_true", help="print the slots and the joint mapping used")
    p.add_argument("--animation", metavar="NAME|INDEX", help="glTF source: which animation (default the first)")
    p.add_argument("--scale", type=float, default=None,
                   help="root translation factor (default: target leg length / source leg length)")  # fmt: skip
    p.add_argument("--root", choices=["legs", "hips"], default="legs",
                   help="what follows the scaled source position: the point between the hip joints (default) or "
                        "the hips joint")  # fmt: skip
    p.add_argument("--no-ground", action="store_true", help="do not move the root to keep the feet on the ground")
    p.add_argument("--no-stance", action="store_true",
                   help="do not correct the root's horizontal path while the source plants a foot (the scaled "
                        "source path as it is; feet may slide more on figures of other proportions)")  # fmt: skip
    p.add_argument("--feet", choices=["lock"], help="clean foot sliding with the IK module (quatrig.ik)")
    p.add_argument("-f", "--force", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run)


def _target(spec: str):
    from ..errors import QuatrigError
    from ..retarget.core import figure_by_name
    from ..retarget.figures import SCHEMES

    if os.path.exists(spec):
        return spec
    figure = figure_by_name(spec)
    if figure is None:
        raise QuatrigError(f"--to {spec}: no such file, and not a built-in figure ({', '.join(SCHEMES)})")
    return figure


def run(args) -> int:
    from .. import io
    from ..errors import QuatrigError
    from ..retarget import retarget
    from ..retarget.core import RetargetPlan, _as_clip, _as_skeleton
    from ..retarget.mapping import resolve_mapping

    if not args.out and not args.show_map and not args.save_map:
        raise QuatrigError("give -o OUT to write the result (or --show-map / --save-map for the mapping only)")
    if args.save_map:
        _args.check_output(args.save_map, args.force)
    if args.out:
        _args.check_output(args.out, args.force)
        ext = io._ext(args.out)
        if ext not in io.writers():
            raise QuatrigError(f"cannot write {ext or 'files without an extension'!r}; supported: "
                               f"{', '.join(io.writers())}")  # fmt: skip
    _args.check_input(args.source)
    opts = {"animation": args.animation} if args.animation is not None else {}
    clip = io.load(args.source, **opts) if opts else _as_clip(args.source)
    if isinstance(clip, list):
        clip = clip[0]
    if not clip.name:
        clip.name = os.path.splitext(os.path.basename(args.source))[0]
    target = _target(args.target)
    tgt, tname = _as_skeleton(target)
    mapping = args.map if args.map else "auto"
    m = resolve_mapping(clip.skeleton, tgt, mapping, source_name=os.path.basename(args.source), target_name=tname,
                        verbose=True)  # fmt: skip
    if args.show_map:
        if m.source_slots is not None:
            print(f"source slots ({m.source_slots.scheme}):\n{m.source_slots.table()}")
        if m.target_slots is not None:
            print(f"target slots ({m.target_slots.scheme}):\n{m.target_slots.table()}")
        print("mapping (target ← source):")
        print(m.table(tgt))
        plan = RetargetPlan(clip.skeleton, tgt, m, scale="legs" if args.scale is None else args.scale)
        print(f"root: {plan.root} (scale {plan.scale:.6g}, from {plan.scale_from})")
    if args.save_map:
        with open(args.save_map, "w", encoding="utf-8") as f:
            f.write(m.to_toml(tgt))
        print(f"wrote {args.save_map} ({len(m.drives)} joints mapped)", file=sys.stderr)
    if not args.out:
        return 0
    out = retarget(clip, tgt, m, scale="legs" if args.scale is None else args.scale, ground=not args.no_ground,
                   root=args.root, stance=not args.no_stance, feet=args.feet, verbose=False)  # fmt: skip
    path = io.save(out, args.out, overwrite=args.force)
    print(f"wrote {path} ({len(out)} frames at {out.fps:g} fps, {len(tgt)} joints)", file=sys.stderr)
    return 0
