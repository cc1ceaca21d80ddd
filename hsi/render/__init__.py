"""Offscreen rendering of motions in scenes (pyrender EGL / OSMesa), cameras, and the video, GIF
and contact-sheet writers. `hsi.render.renderer` is the public API and the `hsi render` verb."""
