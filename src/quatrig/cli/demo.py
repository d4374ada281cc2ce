"""``quatrig demo``: the built-in figure."""

from __future__ import annotations

import numpy as np


def register(sub) -> None:
    p = sub.add_parser("demo", help="show the built-in humanoid", description="Show the built-in humanoid figure.")
    p.add_argument("--frames", type=int, default=3, help="how many frames of joint positions to print")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..figures import humanoid
    from ..quat import from_axis_angle

    sk = humanoid()
    print(sk)
    n = max(1, args.frames)
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    angles = np.linspace(0, np.pi / 2, n)
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], angles)
    rot[:, sk.index("RightUpperArm")] = from_axis_angle([0, 0, -1], angles)
    pos = sk.fk(rot).positions
    for f in range(n):
        print(f"\nframe {f}: arms raised {np.degrees(angles[f]):.0f}°")
        for j, name in enumerate(sk.names):
            x, y, z = pos[f, j]
            print(f"  {name:<16} {x:8.3f} {y:8.3f} {z:8.3f}")
    return 0
