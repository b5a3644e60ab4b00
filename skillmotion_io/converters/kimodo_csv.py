"""Kimodo CSV (ProtoMotions): Unitree's 36 columns, but the root quaternion is w,x,y,z; 30 fps."""

from __future__ import annotations

from skillmotion_io.converters.unitree_csv import UnitreeCsvConverter


class KimodoCsvConverter(UnitreeCsvConverter):
    format_id = "kimodo-csv"
    priority = 20
    description = "Kimodo CSV (root xyz, quaternion w,x,y,z, 29 joints; 30 fps unless --fps)"
    quaternion_order = "wxyz"
    default_fps = 30.0
