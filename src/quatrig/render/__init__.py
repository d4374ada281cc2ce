"""Rendering: one OpenGL 3.3 renderer (moderngl) for the window and for offscreen PNG/GIF/MP4 output.

Names are imported lazily so ``import quatrig.render`` does not load OpenGL until something draws::

    from quatrig.render import render_file, render_image, Scene, Character
    render_file(clip, "walk.mp4", size=(1280, 720))

A clip's skinned meshes (``clip.meshes``) are drawn GPU-skinned (DQS or LBS, :mod:`quatrig.render.skinning`);
``Character(clip, body=True)`` puts the generated body on a skeleton without one.
"""

from __future__ import annotations

import importlib

__all__ = [
    "Camera", "Scene", "Character", "Path", "Label", "PALETTE", "Renderer", "OffscreenRenderer",
    "FrameWriter", "render_image", "render_file", "camera_from_spec", "create_offscreen_context",
    "has_display", "Player", "Viewer", "play", "gimbal_scene", "twist_scene", "twist_demo", "SkinnedMeshDrawer",
]  # fmt: skip

_WHERE = {
    "Camera": "camera", "Scene": "scene", "Character": "scene", "Path": "scene", "Label": "scene",
    "PALETTE": "scene", "Renderer": "renderer", "OffscreenRenderer": "offscreen", "FrameWriter": "video",
    "render_image": "output", "render_file": "output", "camera_from_spec": "output",
    "create_offscreen_context": "context", "has_display": "context", "Player": "player", "Viewer": "viewer",
    "play": "viewer", "gimbal_scene": "gimbal", "twist_scene": "twist", "twist_demo": "twist",
    "SkinnedMeshDrawer": "skinned",
}  # fmt: skip


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
