"""MJCF pieces the robots' generated models share: the checkered ground plane and its material.

Only the look is shared; each robot gives the floor its own contact and friction attributes.
"""

from __future__ import annotations


def grid_asset(rgb1: str, rgb2: str, texture_px: int) -> str:
    """The ``<asset>`` block of the checkered ``grid`` material that :func:`floor_geom` uses."""
    return f"""<asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="{rgb1}" rgb2="{rgb2}"
             width="{texture_px}" height="{texture_px}"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>"""


def floor_geom(contact: str) -> str:
    """The infinite ground plane ``floor`` in the grid material, with this robot's ``contact``
    attributes (contype, conaffinity, friction, condim)."""
    return f'<geom name="floor" type="plane" size="0 0 0.05" material="grid" {contact}/>'
