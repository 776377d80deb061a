"""What every rerun entity we log shares: the two timelines, the colours, entity paths, series and state lanes.

Every temporal entity is on two timelines: ``frame`` (a sequence: the clip's frame index) and ``time`` (a
duration in seconds, frame / fps). Bulk data goes through ``send_columns``, one call per entity.
"""

from __future__ import annotations

import colorsys

import numpy as np
import rerun as rr

APPLICATION_ID = "wmlabel"
FRAME_TIMELINE = "frame"
TIME_TIMELINE = "time"
GROUND_Z_M = 0.002  # P(t) and S(t) drawn just above the ground so they are not hidden by it

RED = (220, 45, 40)
BLUE = (40, 110, 220)
GREEN = (40, 170, 80)
ORANGE = (240, 140, 20)
LIGHT_GREY = (200, 200, 200)


def rgba_int(rgb, a: int = 255) -> int:
    """An RGB triple and alpha as rerun's packed 0xRRGGBBAA integer."""
    r, g, b = (int(v) for v in rgb)
    return (r << 24) | (g << 16) | (b << 8) | a


def entity_path(*parts: str) -> str:
    """``parts`` joined by '/', every part after the first escaped (joint and body names may hold '/' or spaces)."""
    return "/".join(rr.escape_entity_path_part(p) if i else p for i, p in enumerate(parts))


def time_indexes(frames: np.ndarray, fps: float) -> list[rr.TimeColumn]:
    """The ``frame`` and ``time`` (s) index columns of the given frame numbers of a clip at ``fps``."""
    frames = np.asarray(frames, dtype=np.int64)
    return [rr.TimeColumn(FRAME_TIMELINE, sequence=frames), rr.TimeColumn(TIME_TIMELINE, duration=frames / float(fps))]


def joint_palette(joint_names) -> np.ndarray:
    """(K, 3) distinct RGB per joint, hue by position in the joint order (limbs get neighbouring hues)."""
    K = max(len(joint_names), 1)
    colors = [[round(255 * c) for c in colorsys.hsv_to_rgb(i / K, 0.75, 0.85)] for i in range(len(joint_names))]
    return np.array(colors, dtype=np.uint8).reshape(-1, 3)


def log_series(rec, entity: str, values: np.ndarray, idx, name: str, color, width: float = 1.5) -> None:
    """One named time-series line of per-frame ``values`` on the ``idx`` timelines (``color`` None: rerun's)."""
    colors = None if color is None else [tuple(int(c) for c in color)]
    rec.log(entity, rr.SeriesLines(names=[name], colors=colors, widths=[width]), static=True)
    rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def log_state_lane(rec, entity: str, values: list[str], fps: float, config: dict[str, tuple]) -> None:
    """A state timeline lane: one StateChange per change of ``values`` (per frame); '' = a gap.

    ``config`` maps each state value to its (label, RGB)."""
    vals = np.asarray(values, dtype=object)
    if len(vals) == 0:
        return
    change = np.flatnonzero(np.concatenate([[True], vals[1:] != vals[:-1]]))
    rec.log(
        entity,
        rr.StateConfiguration(
            values=list(config),
            labels=[c[0] for c in config.values()],
            colors=[rgba_int(c[1]) for c in config.values()],
        ),
        static=True,
    )
    rec.send_columns(
        entity, indexes=time_indexes(change, fps), columns=rr.StateChange.columns(state=[str(v) for v in vals[change]])
    )
