"""Global joint positions reader: ``.npz`` with ``global_joint_positions`` (T, J, 3), as
holosoma-retargeting writes it, or a bare ``.npy`` holding that array alone.

Optional ``.npz`` fields: ``joint_names`` (J,) (a plain text array), ``fps``, ``up_axis`` (``"z"`` or
``"y"``), ``units`` (``"m"``, ``"cm"``, ``"mm"``), ``height`` (the subject's stature, m). The joint
order is a preset of :mod:`wmlabel.ingest.layouts`, named by ``--layout`` where the file has no names
(and checked against them where it has). What the file lacks comes from :class:`PositionOptions`
(``--fps``, ``--up-axis``, ``--units``), then the layout (its up axis), then metres.

The clip becomes a :class:`~wmlabel.motion.HumanMotion` with the SMPL joints the layout maps (in SMPL
order), Z-up, metres, the floor at z = 0 (the lowest stance sole, :func:`~wmlabel.ingest.skeleton.stance_floor_z`:
joint positions sit above the sole); orientations from the limb directions
(:mod:`wmlabel.ingest.limb_frames`). Stature: ``--height-m``, else the file's ``height``, else the
SMPL neutral stature scaled by the leg length (hip → knee → ankle, median over frames).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.common import clip_id_for, float_array, source_record
from wmlabel.ingest.layouts import LAYOUTS, Layout, normalise_joint_name
from wmlabel.ingest.limb_frames import orientations_from_positions
from wmlabel.ingest.skeleton import (
    NEUTRAL_STATURE_M,
    REQUIRED_SMPL,
    SMPL_JOINT_NAMES,
    SMPL_PARENTS,
    Y_UP_TO_Z_UP,
    foot_heights_m,
    stance_floor_z,
    stature_from_leg_m,
)
from wmlabel.log import warn

POSITIONS_FIELD = "global_joint_positions"
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UP_AXES = ("z", "y")
#: statures (m) a reading in the given units must give to be taken as a person
_STATURE_RANGE_M = (0.5, 2.6)
_USED = (POSITIONS_FIELD, "joint_names", "fps", "up_axis", "units", "height")


@dataclass
class PositionOptions:
    """What a joint-positions file may lack: ``layout`` (a preset name), ``fps``, ``up_axis`` (z | y),
    ``units`` (m | cm | mm). Checked on construction (an :class:`InputError` naming the option).
    ``fps_is_output_rate``: set by the retarget, whose ``--fps`` is the output rate, so a file's own
    rate overrides it without a warning."""

    layout: str | None = None
    fps: float | None = None
    up_axis: str | None = None
    units: str | None = None
    fps_is_output_rate: bool = False

    def __post_init__(self) -> None:
        if self.layout is not None:
            self.layout = str(self.layout).strip().lower()
            if self.layout not in LAYOUTS:
                raise InputError(f"--layout '{self.layout}' is not a layout (known: {', '.join(LAYOUTS)})")
        if self.fps is not None and not (isinstance(self.fps, (int, float)) and np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"--fps must be a positive number, got {self.fps!r}")
        if self.up_axis is not None:
            self.up_axis = str(self.up_axis).strip().lower()
            if self.up_axis not in UP_AXES:
                raise InputError(f"--up-axis must be z or y, got '{self.up_axis}'")
        if self.units is not None:
            self.units = str(self.units).strip().lower()
            if self.units not in UNITS_M:
                raise InputError(f"--units must be one of {', '.join(UNITS_M)}, got '{self.units}'")

    def given(self) -> dict:
        """The options set, for the record (empty when none is)."""
        return {k: v for k, v in vars(self).items() if v is not None and k != "fps_is_output_rate"}


def is_positions_npz(path: Path) -> bool:
    """Whether an ``.npz`` archive holds ``global_joint_positions`` (judged from its member names, nothing
    loaded; False for anything unreadable, which the AMASS reader then reports)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            return f"{POSITIONS_FIELD}.npy" in zf.namelist()
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def load_npy(path: Path) -> np.ndarray:
    """A single ``.npy`` array, read without pickle (``allow_pickle=False``): an object array, a pickle, an
    ``.npz`` under an ``.npy`` name or a damaged file is an InputError naming the file."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", path) from None
    if not head.startswith(b"\x93NUMPY"):
        what = "an .npz archive (name it .npz)" if head.startswith(b"PK") else "empty" if not head else "another file"
        raise InputError(f"is not an .npy array: it is {what}", path)
    try:
        return np.load(path, allow_pickle=False)
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickled" in str(exc):
            hint = "pickles are never loaded from data files"
            raise InputError(f"holds Python objects (a pickle); {hint}", path) from None
        raise InputError(f"is not a readable .npy array ({str(exc)[:120]})", path) from None
    except (OSError, EOFError, MemoryError) as exc:
        raise InputError(f"is not a readable .npy array ({type(exc).__name__}: {str(exc)[:120]})", path) from None


def _load(path: Path) -> dict:
    from wmlabel.safe_load import load_npz

    if path.suffix.lower() == ".npy":
        return {POSITIONS_FIELD: load_npy(path)}
    d, dropped = load_npz(path, plain_fields=_USED)
    if dropped:
        warn(f"{path}: field(s) {dropped} hold Python objects; not unpickled, not used")
    return d


def _scalar(d: dict, key: str, path: Path):
    """A one-value field as a Python value (None when absent); text decoded."""
    if key not in d:
        return None
    a = np.asarray(d[key])
    if a.size != 1:
        raise InputError(f"field '{key}' must hold one value, has shape {a.shape}", path)
    v = a.reshape(-1)[0]
    return v.decode("utf-8", "replace") if isinstance(v, bytes) else v.item() if hasattr(v, "item") else v


def _positive(d: dict, key: str, path: Path) -> float | None:
    v = _scalar(d, key, path)
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(f"field '{key}' must be a positive number, got {v!r}", path) from None
    if not (np.isfinite(x) and x > 0):
        raise InputError(f"field '{key}' must be a positive number, got {v!r}", path)
    return x


def _choice(d: dict, key: str, allowed, path: Path) -> str | None:
    v = _scalar(d, key, path)
    if v is None:
        return None
    s = str(v).strip().lower()
    if s not in allowed:
        raise InputError(f"field '{key}' is {v!r}, expected one of {', '.join(allowed)}", path)
    return s


def _positions(d: dict, path: Path) -> np.ndarray:
    """The (T, J, 3) float64 positions field, checked: present, three-dimensional, non-empty, finite."""
    if POSITIONS_FIELD not in d:
        raise InputError(f"has no '{POSITIONS_FIELD}' (keys: {', '.join(sorted(d))})", path)
    P = float_array(d[POSITIONS_FIELD], POSITIONS_FIELD, path)
    if P.ndim != 3 or P.shape[2] != 3:
        raise InputError(f"field '{POSITIONS_FIELD}' has shape {P.shape}, expected (T, J, 3)", path)
    if P.shape[0] == 0 or P.shape[1] == 0:
        raise InputError(f"field '{POSITIONS_FIELD}' has shape {P.shape}: no frames or no joints", path)
    bad = ~np.isfinite(P)
    if bad.any():
        t = int(np.argwhere(bad)[0][0])
        raise InputError(f"field '{POSITIONS_FIELD}' has {int(bad.sum())} NaN/inf value(s), first at frame {t}", path)
    return P


def _joint_names(d: dict, J: int, path: Path) -> list[str] | None:
    if "joint_names" not in d:
        return None
    a = np.asarray(d["joint_names"])
    if a.dtype.kind not in "US":
        raise InputError(f"field 'joint_names' holds {a.dtype} values, expected text", path)
    names = [n.decode("utf-8", "replace") if isinstance(n, bytes) else str(n) for n in a.reshape(-1)]
    if a.ndim != 1 or len(names) != J:
        raise InputError(
            f"field 'joint_names' has {len(names)} name(s) (shape {a.shape}) for {J} joints in '{POSITIONS_FIELD}'",
            path,
        )
    keys = [normalise_joint_name(n) for n in names]
    dup = sorted({n for n, k in zip(names, keys) if keys.count(k) > 1})
    if dup:
        raise InputError(f"field 'joint_names' names a joint twice: {', '.join(dup)}", path)
    return names


def _unknown(layout: Layout, names: list[str]) -> list[str]:
    keys = layout.key_of()
    return [n for n in names if normalise_joint_name(n) not in keys]


def resolve_layout(names: list[str] | None, num_joints: int, layout: str | None, path: Path) -> tuple[Layout, list]:
    """The layout of a file and, per file column, that layout's spelling of the joint. ``layout`` names it
    (checked against ``names`` where given); else it is the first preset knowing every name, or the only
    preset with ``num_joints`` joints. InputError for a count or names no preset fits."""
    if layout is not None:
        lay = LAYOUTS[layout]
        if names is None:
            if num_joints != lay.num_joints:
                raise InputError(
                    f"'{POSITIONS_FIELD}' has {num_joints} joints; layout '{lay.name}' has {lay.num_joints}", path
                )
            return lay, list(lay.joints)
        bad = _unknown(lay, names)
        if bad:
            raise InputError(
                f"joint_names not in layout '{lay.name}': {', '.join(bad[:8])}"
                f"{' ...' if len(bad) > 8 else ''} (it has: {', '.join(lay.joints[:24])}"
                f"{' ...' if lay.num_joints > 24 else ''})",
                path,
            )
        keys = lay.key_of()
        return lay, [keys[normalise_joint_name(n)] for n in names]
    if names is not None:
        for lay in LAYOUTS.values():
            if not _unknown(lay, names):
                keys = lay.key_of()
                return lay, [keys[normalise_joint_name(n)] for n in names]
        nearest = min(LAYOUTS.values(), key=lambda lay: len(_unknown(lay, names)))
        bad = _unknown(nearest, names)
        raise InputError(
            f"joint_names fit no layout: the nearest, '{nearest.name}', does not know {', '.join(bad[:8])}"
            f"{' ...' if len(bad) > 8 else ''} (layouts: {', '.join(LAYOUTS)}; --layout checks one)",
            path,
        )
    fits = [lay.name for lay in LAYOUTS.values() if lay.num_joints == num_joints]
    counts = ", ".join(f"{lay.name} {lay.num_joints}" for lay in LAYOUTS.values())
    if not fits:
        raise InputError(f"'{POSITIONS_FIELD}' has {num_joints} joints, which fits no layout ({counts})", path)
    if len(fits) > 1:
        raise InputError(
            f"'{POSITIONS_FIELD}' has {num_joints} joints and no joint_names: the layouts {', '.join(fits)} all "
            f"have {num_joints}; give --layout",
            path,
        )
    return LAYOUTS[fits[0]], list(LAYOUTS[fits[0]].joints)


def _pick(file_value, option, default, what: str, option_name: str, path: Path, quiet: bool = False):
    """The file's value, else the option, else the default; an option the file contradicts is ignored, with
    a warning unless ``quiet`` (options fill in only what the file lacks)."""
    if file_value is not None:
        if option is not None and option != file_value and not quiet:
            warn(f"{path}: the file says {what} = {file_value!r}; {option_name} {option!r} ignored (it fills in "
                 "only what a file lacks)")
        return file_value, "file"
    if option is not None:
        return option, "option"
    return default, "default"


def smpl_subset(smpl_names) -> tuple[list[str], list[int]]:
    """The SMPL joints of ``smpl_names`` in SMPL order and each one's parent index among them (its
    nearest SMPL ancestor present; -1 for the root)."""
    present = set(smpl_names)
    names = [n for n in SMPL_JOINT_NAMES if n in present]
    parents = []
    for n in names:
        p = SMPL_PARENTS[SMPL_JOINT_NAMES.index(n)]
        while p >= 0 and SMPL_JOINT_NAMES[p] not in present:
            p = SMPL_PARENTS[p]
        parents.append(-1 if p < 0 else names.index(SMPL_JOINT_NAMES[p]))
    return names, parents


def leg_length_m(pos_m: np.ndarray, names: list[str]) -> float:
    """Median over frames of the mean (hip → knee + knee → ankle) length of both legs (m)."""
    idx = {n: k for k, n in enumerate(names)}
    legs = [
        np.linalg.norm(pos_m[:, idx[f"{s}_knee"]] - pos_m[:, idx[f"{s}_hip"]], axis=-1)
        + np.linalg.norm(pos_m[:, idx[f"{s}_ankle"]] - pos_m[:, idx[f"{s}_knee"]], axis=-1)
        for s in ("left", "right")
    ]
    return float(np.median((legs[0] + legs[1]) / 2))


def _leg_and_stature(pos_m: np.ndarray, names: list[str], units_assumed: bool, path: Path) -> tuple[float, float]:
    """(leg length, stature estimate) in m; with the units assumed (metres by default), a stature no person
    has is refused, naming the unit that fits."""
    leg = leg_length_m(pos_m, names)
    est = stature_from_leg_m(leg)
    if units_assumed and not (_STATURE_RANGE_M[0] <= est <= _STATURE_RANGE_M[1]):
        guess = min(UNITS_M, key=lambda u: abs(np.log(max(est * UNITS_M[u], 1e-12) / NEUTRAL_STATURE_M)))
        raise InputError(
            f"read in metres the legs are {leg:.3g} m long (a stature of {est:.3g} m): the positions are not in "
            f"metres; give --units ({guess} fits)",
            path,
        )
    return leg, est


def read_positions(path: str | Path, options: PositionOptions | None = None, height_m: float | None = None) -> list:
    """One joint-positions file → [HumanMotion] (see the module doc). ``height_m`` overrides the stature."""
    from wmlabel.motion import HumanMotion

    path = Path(path)
    opt = options if options is not None else PositionOptions()
    if path.suffix.lower() == ".npy" and opt.layout is None:
        raise InputError(
            f"is a bare .npy array of joint positions, with no joint names: give --layout ({', '.join(LAYOUTS)})",
            path,
        )
    d = _load(path)
    P = _positions(d, path)
    names = _joint_names(d, P.shape[1], path)
    layout, file_joints = resolve_layout(names, P.shape[1], opt.layout, path)
    smpl_of = {fj: layout.smpl[fj] for fj in file_joints if fj in layout.smpl}
    missing = [r for r in REQUIRED_SMPL if r not in smpl_of.values()]
    if missing:
        inv = {v: k for k, v in layout.smpl.items()}
        raise InputError(
            f"lacks joints the retarget needs: {', '.join(f'{inv[m]} ({m})' for m in missing)} "
            f"(layout '{layout.name}')",
            path,
        )
    fps, fps_from = _pick(_positive(d, "fps", path), opt.fps, None, "fps", "--fps", path, opt.fps_is_output_rate)
    if fps is None:
        raise InputError("has no frame rate (no 'fps' field): give --fps", path)
    up, up_from = _pick(_choice(d, "up_axis", UP_AXES, path), opt.up_axis, layout.up_axis, "up_axis", "--up-axis", path)
    units, units_from = _pick(_choice(d, "units", UNITS_M, path), opt.units, "m", "units", "--units", path)
    file_height = _positive(d, "height", path)

    smpl_names, parents = smpl_subset(smpl_of.values())
    col = {v: file_joints.index(k) for k, v in smpl_of.items()}
    pos = P[:, [col[n] for n in smpl_names]] * UNITS_M[units]
    if up == "y":
        pos = pos @ Y_UP_TO_Z_UP.T
    leg, est = _leg_and_stature(pos, smpl_names, units_from == "default", path)
    h = float(height_m) if height_m is not None else file_height if file_height is not None else est
    ankle_h, toe_h = foot_heights_m(h)
    floor_z = stance_floor_z(pos, smpl_names, fps, ankle_h, toe_h)
    pos[..., 2] -= floor_z
    md = {
        "source": source_record(path, f"positions_{layout.name}"),
        "ingest": {
            "layout": layout.name,
            "source_fps": fps,
            "fps_from": fps_from,
            "up_axis": up,
            "up_axis_from": up_from,
            "units": units,
            "units_from": units_from,
            "height_from": "option" if height_m is not None else "file" if file_height is not None else "leg_length",
            "height_estimated_m": est,
            "leg_length_m": leg,
            "floor_shift_m": -floor_z,
            "ankle_height_m": ankle_h,
            "toe_height_m": toe_h,
            "skeleton": "positions",
            "file_joints": [file_joints[col[n]] for n in smpl_names],
            "orientations": "limb_directions",
        },
    }  # fmt: skip
    return [
        HumanMotion(
            clip_id=clip_id_for(path),
            fps=float(fps),
            joint_names=smpl_names,
            joint_parents=parents,
            joint_pos_m=pos,
            joint_quat_wxyz=orientations_from_positions(pos, smpl_names, parents),
            subject_height_m=h,
            metadata=md,
        )
    ]


def layout_positions(human, layout: str, up_axis: str | None = None) -> np.ndarray:
    """(T, J, 3) the positions of a clip with SMPL-named joints (``human.joint_pos_m``, Z-up, m) in the
    joint order of ``layout``, in that layout's up axis (or ``up_axis``): what a joint-positions file of
    that layout holds. A file joint with no SMPL counterpart takes its stand-in's position (the hand joint
    for fingers), a SMPL joint the clip lacks its nearest SMPL ancestor's."""
    lay = LAYOUTS[layout]
    names = list(human.joint_names)
    out = np.empty((human.num_frames, lay.num_joints, 3))
    for k, fj in enumerate(lay.joints):
        j = lay.smpl.get(fj) or lay.stand_in[fj]
        while j not in names:
            j = SMPL_JOINT_NAMES[SMPL_PARENTS[SMPL_JOINT_NAMES.index(j)]]
        out[:, k] = human.joint_pos_m[:, names.index(j)]
    if (up_axis or lay.up_axis) == "y":
        out = out @ Y_UP_TO_Z_UP  # Z-up → Y-up: the inverse (transpose) of the Y-up → Z-up turn
    return out
