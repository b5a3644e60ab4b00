"""Joint-space motion: assembling assets from positions, framing, the ground, glitches, normalisation, segmentation,
the standing pose, the splice state a composer compares, and generated clips.

Functions of trajectories; nothing here opens a library. Forward kinematics (:mod:`skillmotion_io.kinematics`)
and the quaternion helpers (:mod:`skillmotion_io.rotations`) stay beside this package: the data model,
validation, the converters and exporters use them too, and they know nothing of clips or skills.
"""
