"""Ground levelling and foot-contact inference from forward kinematics.

Sources disagree on where the floor is (asap references float ~6 cm, gmt sits ~2 cm
low), and that height gap was measured to be half of the boundary mismatch between
clips of different sources. Levelling puts the feet on z = 0 where they support the
body; contacts are then read from foot height and speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillmotion_io.kinematics import CollisionFK

CONTACT_HEIGHT_M = 0.03  # a foot whose lowest point is below this is on the floor (if it is also slow)
CONTACT_SPEED_MPS = 0.35  # ... and moving slower than this
SUPPORT_SPEED_MPS = 0.15  # the lowest foot counts as supporting the body for levelling below this speed
MIN_SUPPORT_FRAMES = 3


SMOOTH_FRAMES = 5  # width of the median and mean filters on the support heights (1/6 s at 30 Hz)


@dataclass(frozen=True, eq=False)
class GroundFit:
    """Where the floor was under the supporting foot in every frame, and how that was found.

    Sources err by a height that changes over a clip (video-retargeted references
    float ~12 cm while standing yet touch the floor when crouching), so the floor is
    fitted per frame: the lowest foot's height wherever that foot is still (bearing
    weight), interpolated through flight and swing, then smoothed.
    """

    offset_m: np.ndarray  # (T,) subtract from every height in that frame
    support_frames: int
    method: str  # "support_per_frame" or "low_percentile"

    def to_dict(self) -> dict:
        o = self.offset_m
        return {"method": self.method, "support_frames": self.support_frames,
                "offset_mean_m": round(float(o.mean()), 5), "offset_min_m": round(float(o.min()), 5),
                "offset_max_m": round(float(o.max()), 5)}


def _filtered(x: np.ndarray, width: int, how: str) -> np.ndarray:
    if x.shape[0] < width:
        return x
    pad = width // 2
    padded = np.pad(x, pad, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, width)
    return np.median(windows, axis=1) if how == "median" else windows.mean(axis=1)


def foot_speeds(fk: CollisionFK, fps: float) -> np.ndarray:
    """(T, 2) horizontal speed of each foot (central differences, one-sided at the ends)."""
    xy = fk.foot_pos[..., :2]
    if xy.shape[0] < 2:
        return np.zeros(xy.shape[:2])
    v = np.gradient(xy, 1.0 / fps, axis=0)
    return np.linalg.norm(v, axis=-1)


def fit_ground(fk: CollisionFK, fps: float) -> GroundFit:
    """The floor height under the body in every frame (see :class:`GroundFit`)."""
    speed = foot_speeds(fk, fps)
    lower = np.argmin(fk.foot_low_z, axis=1)
    frames = np.arange(fk.foot_low_z.shape[0])
    low_z = fk.foot_low_z[frames, lower]
    still = speed[frames, lower] < SUPPORT_SPEED_MPS
    if still.sum() < MIN_SUPPORT_FRAMES:
        return GroundFit(np.full(frames.shape, float(np.percentile(low_z, 5))), 0, "low_percentile")
    support = frames[still]
    heights = _filtered(low_z[still], SMOOTH_FRAMES, "median")  # one noisy support frame is not the floor
    offset = _filtered(np.interp(frames, support, heights), SMOOTH_FRAMES, "mean")
    # a swing foot that dips below the supporting one marks the floor there: no foot goes through it
    offset = np.minimum(offset, low_z)
    return GroundFit(offset, int(still.sum()), "support_per_frame")


def infer_contacts(fk: CollisionFK, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Contacts (0/1) and confidence in [0.5, 1] per foot from height above the floor and speed.

    Confidence grows with the distance from both decision thresholds: a foot 1 cm
    above the threshold and nearly still is a less certain "no contact" than one 20 cm up.
    """
    speed = foot_speeds(fk, fps)
    h = fk.foot_low_z
    contact = (h < CONTACT_HEIGHT_M) & (speed < CONTACT_SPEED_MPS)
    margin_h = np.abs(h - CONTACT_HEIGHT_M) / CONTACT_HEIGHT_M
    margin_v = np.abs(speed - CONTACT_SPEED_MPS) / CONTACT_SPEED_MPS
    # the deciding margin: for a contact both must hold (the smaller counts); for none, either suffices
    margin = np.where(contact, np.minimum(margin_h, margin_v),
                      np.maximum(np.where(h >= CONTACT_HEIGHT_M, margin_h, 0), np.where(speed >= CONTACT_SPEED_MPS,
                                                                                      margin_v, 0)))
    confidence = 0.5 + 0.5 * np.clip(margin, 0.0, 1.0)
    return contact.astype(np.float64), confidence
