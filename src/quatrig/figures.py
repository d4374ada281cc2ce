"""Built-in figures (``quatrig.figures.humanoid()``)."""

from .skeleton.figures import HUMANOID_JOINTS, humanoid

__all__ = ["humanoid", "HUMANOID_JOINTS"]
