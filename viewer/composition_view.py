"""A composed sequence's segment table and boundary decisions as coloured annotations.

Why these entities: a composed reference is judged at its joins, so the viewer puts the
composer's decisions on the same timeline as the motion:

* ``segments/kind/<kind>``: 1 inside segments of that kind, 0 elsewhere, one colour per kind
  (skill blue, seam orange, bridge red, blend purple): coloured bands under the joint plots.
* ``segments/log``: a ``TextLog`` at each segment's first frame (name, kind, frames, source asset).
* ``segments/path``: the root's path over the floor, one strip per segment in its kind's colour
  and labelled with its name (static), so the 3D view shows where each join happens.
* ``boundaries/d``: the boundary mismatch d at the seam frame (points), ``boundaries/delta``
  the composer's seam/bridge threshold when the config records one, and ``boundaries/log`` a
  ``TextLog`` with d, its terms and the decision.

The seam frame of boundary ``i`` is where skill ``i``'s segment ends in the composed frames
(the splice frames in ``CompositionBoundary`` count frames of the source assets, not these).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from skillmotion_io.model.composition import SEGMENT_KINDS, Composition
from skillmotion_viewer.recorder import FRAME, Recorder, part, time_index

KIND_COLORS = {"skill": (70, 160, 240), "seam": (250, 170, 40), "bridge": (220, 70, 70), "blend": (170, 90, 220)}
OTHER_COLOR = (180, 180, 180)
D_COLOR = (240, 80, 160)
DELTA_COLOR = (160, 160, 160)
_LEVELS = {"skill": "INFO", "seam": "WARN", "bridge": "ERROR", "blend": "DEBUG"}  # the viewer colours levels


def kind_color(kind: str) -> tuple[int, int, int]:
    return KIND_COLORS.get(kind, OTHER_COLOR)


def seam_frames(comp: Composition, frames: int) -> list[int]:
    """The composed frame at which each boundary's transition starts."""
    skills = [s for s in comp.segments if s.kind == "skill"]
    out = []
    for b in comp.boundaries:
        f = skills[b.index].end_frame if b.index < len(skills) else frames - 1
        out.append(int(min(max(f, 0), frames - 1)))
    return out


def log_composition(rec: Recorder, comp: Composition, times: np.ndarray, root_pos: np.ndarray) -> tuple[str, ...]:
    """Log the segment table and boundaries; returns the segment kinds present, in SEGMENT_KINDS order."""
    T = len(times)
    frames = np.arange(T)
    idx = time_index(times, FRAME, frames)
    present = {s.kind for s in comp.segments}
    kinds = tuple(k for k in SEGMENT_KINDS if k in present) + tuple(sorted(present - set(SEGMENT_KINDS)))
    for kind in kinds:
        band = np.zeros(T)
        for s in comp.segments:
            if s.kind == kind:
                band[max(s.start_frame, 0):min(s.end_frame, T)] = 1.0
        rec.scalars(f"segments/kind/{part(kind)}", idx, band, color=kind_color(kind), name=kind)

    segs = [s for s in comp.segments if 0 <= s.start_frame < T]
    if segs:
        starts = np.array([s.start_frame for s in segs])
        texts = [f"{s.kind}: {s.name} (frames {s.start_frame}–{s.end_frame}"
                 + (f", from {s.asset_id}" if s.asset_id else "") + ")" for s in segs]
        rec.send("segments/log", time_index(times[starts], FRAME, starts),
                 rr.TextLog.columns(text=texts, level=[_LEVELS.get(s.kind, "INFO") for s in segs],
                                    color=[kind_color(s.kind) for s in segs]))
        strips, colors, labels = [], [], []
        for s in segs:
            # each strip runs one frame into the next segment so the path has no gaps
            p = np.asarray(root_pos[s.start_frame:min(s.end_frame + 1, T)], dtype=np.float32).copy()
            p[:, 2] = 0.012
            if len(p) >= 2 and np.isfinite(p).all():
                strips.append(p)
                colors.append(kind_color(s.kind))
                labels.append(s.name)
        if strips:
            rec.log("segments/path", rr.LineStrips3D(strips, colors=colors, labels=labels, radii=[0.015],
                                                    show_labels=False), static=True)

    if comp.boundaries:
        at = np.array(seam_frames(comp, T))
        bidx = time_index(times[at], FRAME, at)
        rec.scalars("boundaries/d", bidx, np.array([b.d for b in comp.boundaries]), color=D_COLOR,
                    name="boundary d", points=True)
        texts = [f"boundary {b.index}: {b.from_asset} @ {b.exit_frame} → {b.to_asset} @ {b.entry_frame}: "
                 f"d = {b.d:.3f} → {b.decision}" + (f" ({b.seam_s:.2f} s)" if b.seam_s else "")
                 + " [" + ", ".join(f"{k} {v:.3f}" for k, v in b.terms.items()) + "]"
                 + (f"; {len(b.rejected)} candidates rejected" if b.rejected else "") for b in comp.boundaries]
        rec.send("boundaries/log", bidx,
                 rr.TextLog.columns(text=texts, level=["WARN" if b.decision == "bridge" else "INFO"
                                                       for b in comp.boundaries]))
        delta = comp.config.get("delta")
        if isinstance(delta, int | float):
            rec.scalars("boundaries/delta", idx, np.full(T, float(delta)), color=DELTA_COLOR, name="delta", width=1.0)
    return kinds
