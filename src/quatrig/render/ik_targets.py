"""IK targets in the window and the ``reach`` demo scene.

:class:`TargetDrag` is what the viewer's ``I`` key turns on: the current clip's IK targets (each figure's
hands and feet) drawn as markers; dragging one with the mouse moves it in the plane facing the camera, and
the limb follows (two-bone IK, within the skeleton's limits) on the displayed pose.  :func:`reach_scene`
builds the ``quatrig demo reach`` scene (limits on, next to limits off, and the target's trace).
"""

from __future__ import annotations

import numpy as np

from ..ik.lock import _default_feet
from .scene import Label, Path, Scene

__all__ = ["TargetDrag", "reach_scene", "effectors"]


def effectors(skeleton) -> list[int]:
    """Joints offered as IK targets: wrists and ankles found by name (:func:`quatrig.ik.limb_roles`), else
    the leaves' grandchildren ends; each needs a parent and a grandparent."""
    from ..ik.human import limb_roles

    roles = limb_roles(skeleton)
    js = [j for j, (r, _) in sorted(roles.items()) if r == "wrist"] + _default_feet(skeleton)
    return [j for j in dict.fromkeys(js) if skeleton.parents[j] >= 0 and skeleton.parents[skeleton.parents[j]] >= 0]


class TargetDrag:
    """Draggable IK targets over a scene's characters (the viewer's ``I`` mode).

    ``targets`` maps (character index, joint) → world position (the character's offset and scale
    included).  While enabled, each character draws its clip's pose with every target solved (two-bone
    IK on the joint's parent and grandparent, within the skeleton's limits): the character's ``raw_at`` is
    wrapped, nothing else of the scene or the renderer changes.  Targets are drawn as ``+`` labels.
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.enabled = False
        self.targets: dict[tuple[int, int], np.ndarray] = {}
        self.active: tuple[int, int] | None = None
        self._depth = 0.0
        self._labels: dict[tuple[int, int], Label] = {}

    def toggle(self, time: float) -> bool:
        """Show the targets (placed on the joints at ``time``) or hide them and restore the clips' own
        poses; returns the new state."""
        self.enabled = not self.enabled
        self.active = None
        for lab in self._labels.values():
            if lab in self.scene.labels:
                self.scene.labels.remove(lab)
        self.targets.clear()
        self._labels.clear()
        for c, ch in enumerate(self.scene.characters):
            ch.__dict__.pop("raw_at", None)  # back to the class's method
            if self.enabled:
                _, pos = ch.world_at(np.array([time]))
                for j in effectors(ch.clip.skeleton):
                    self.targets[(c, j)] = np.array(pos[0, j], dtype=np.float64)
                    self._labels[(c, j)] = Label(self.targets[(c, j)].copy(), "+", "#6fd3ff", 22)
                ch.raw_at = self._solver(c, ch)
        self.scene.labels.extend(self._labels.values())
        return self.enabled

    def _solver(self, c: int, ch):
        cls_raw_at = type(ch).raw_at

        def raw_at(times):
            moved = [(j, p) for (cc, j), p in self.targets.items() if cc == c]
            if not moved:
                return cls_raw_at(ch, times)
            pose = ch.clip.sample(ch.wrap(times))
            rot = self.solve(c, pose.rotations, pose.translations)
            wp = ch.clip.skeleton.fk(rot, pose.translations)
            return wp.rotations, wp.positions

        return raw_at

    def pick(self, camera, x: float, y: float, width: int, height: int, radius_px: float = 14.0) -> bool:
        """Start dragging the target nearest the pixel (x, y) (top-left origin), if within ``radius_px``."""
        best, best_d = None, radius_px
        for key, p in self.targets.items():
            sx, sy, depth = _project(camera, p, width, height)
            d = float(np.hypot(sx - x, sy - y))
            if depth > 0 and d < best_d:
                best, best_d, self._depth = key, d, depth
        self.active = best
        for key, lab in self._labels.items():
            lab.color = "#ffd24a" if key == best else "#6fd3ff"
        return best is not None

    def drag(self, camera, x: float, y: float, width: int, height: int) -> None:
        """Move the active target under the pixel (x, y), at its depth from the camera."""
        if self.active is None:
            return
        p = _unproject(camera, x, y, self._depth, width, height)
        self.targets[self.active] = p
        self._labels[self.active].position = p.copy()

    def release(self) -> None:
        self.active = None
        for lab in self._labels.values():
            lab.color = "#6fd3ff"

    def solve(self, c: int, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
        """Local rotations (T, J, 4) of character ``c`` with its targets solved (two-bone IK, limits on)."""
        from ..ik import two_bone

        ch = self.scene.characters[c]
        scale = float(getattr(ch, "scale", 1.0) or 1.0)
        rot = rotations
        for (cc, j), p in self.targets.items():
            if cc == c:
                goal = np.broadcast_to((p - ch.offset) / scale, rot.shape[:-2] + (3,))
                rot = two_bone(ch.clip.skeleton, rot, j, goal, translations=translations)
        return rot


def _matrices(camera, width: int, height: int):
    aspect = width / max(height, 1)
    return np.asarray(camera.projection(aspect), dtype=np.float64) @ np.asarray(camera.view(), dtype=np.float64)


def _project(camera, p, width: int, height: int) -> tuple[float, float, float]:
    m = _matrices(camera, width, height)
    c = m @ np.append(p, 1.0)
    if c[3] <= 1e-9:
        return -1e9, -1e9, -1.0
    ndc = c[:3] / c[3]
    return (ndc[0] + 1) * 0.5 * width, (1 - ndc[1]) * 0.5 * height, float(c[3])


def _unproject(camera, x: float, y: float, depth: float, width: int, height: int) -> np.ndarray:
    """The world point at pixel (x, y) whose clip-space w equals ``depth`` (the dragged target's depth)."""
    m = _matrices(camera, width, height)
    inv = np.linalg.inv(m)
    ndc_x, ndc_y = 2 * x / width - 1, 1 - 2 * y / height
    # points along the pixel's ray: solve for the one at the given w
    near = inv @ np.array([ndc_x, ndc_y, -1.0, 1.0])
    far = inv @ np.array([ndc_x, ndc_y, 1.0, 1.0])
    near, far = near[:3] / near[3], far[:3] / far[3]
    w_near = (m @ np.append(near, 1.0))[3]
    w_far = (m @ np.append(far, 1.0))[3]
    s = (depth - w_near) / (w_far - w_near) if w_far != w_near else 0.0
    return near + s * (far - near)


def reach_scene(show_axes: bool = False, show_names: bool = False, show_grid: bool = True, fps: float = 60.0):
    """The ``quatrig demo reach`` scene: limits on (left), limits off (right), each with the target's trace."""
    from ..ik.demos import reach_demo

    d = reach_demo(fps)
    scene = Scene([d.clip_limited, d.clip_free], show_axes=show_axes, show_names=show_names, show_grid=show_grid,
                  title="reach: limits on | limits off")  # fmt: skip
    scene.arrange()
    scene.view_angles = (np.radians(12.0), np.radians(30.0))  # from the front, a little above: the elbows show
    for ch, text in zip(scene.characters, ("limits on", "limits off"), strict=True):
        scene.paths.append(Path(d.target + ch.offset, color="#ffd24a", radius=0.006, times=d.times))
        top = ch.all_positions(60).reshape(-1, 3)
        scene.labels.append(Label(np.array([top[:, 0].mean(), top[:, 1].max() + 0.15, top[:, 2].mean()]), text))
    return scene, d
