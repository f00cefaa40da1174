"""Colours of the time-space diagram: the engine's one lookup table for the uint8 encoding
0 empty, 1 + v (engine.render.palette, where it is defined; re-exported here for the app's views)."""

from __future__ import annotations

from engine.render.palette import EMPTY, lookup_table, rgb_image, speed_colors

__all__ = ["EMPTY", "lookup_table", "rgb_image", "speed_colors"]
