"""Rendering: one OpenGL 3.3 renderer for the window and for offscreen PNG/GIF/MP4 output."""
