"""Forward kinematics of an embodiment's MuJoCo model, for checks that need geometry.

Ground levelling, contact inference and the ground-penetration and foot-skating
checks all ask the same questions per frame: how low is each foot's collision
geometry, where is each foot, and how low is any other collision geometry. The
runner's fall check asks how low every collision geometry is (which parts a reference
puts on the floor). Exporters ask where every body is and how fast it moves
(:meth:`RobotKinematics.body_states`). This package answers them with
``mujoco.mj_kinematics`` on the profile's model (meshes stripped: collision geometry
is primitive) where MuJoCo is installed (the ``sim`` extra), and otherwise with the
NumPy reading of the same MJCF file, so the core install converts, validates and exports
without a simulator.

The package's rooms: :mod:`~skillmotion_io.kinematics.base` (the results and the interface),
:mod:`~skillmotion_io.kinematics.mujoco` and :mod:`~skillmotion_io.kinematics.mjcf` (the two
backends), :mod:`~skillmotion_io.kinematics.factory` (which one a caller gets). Callers outside the
package import the names below from ``skillmotion_io.kinematics``.
"""

from skillmotion_io.kinematics.base import BodyStates, CollisionFK, GeometryTable, RobotKinematics
from skillmotion_io.kinematics.factory import have_mujoco, kinematics_for, mujoco_kinematics_for
from skillmotion_io.kinematics.mjcf import MjcfError, MjcfKinematics
from skillmotion_io.kinematics.mujoco import CollisionGeometry, MujocoKinematics, strip_visuals

__all__ = ["BodyStates", "CollisionFK", "CollisionGeometry", "GeometryTable", "MjcfError", "MjcfKinematics",
           "MujocoKinematics", "RobotKinematics", "have_mujoco", "kinematics_for", "mujoco_kinematics_for",
           "strip_visuals"]
