"""GMR (General Motion Retargeting) robot motion ``.pkl``: a pickled dict of numpy arrays.

========================  =============  ===========================================================
``fps``                   int or float   frames per second (an int when the rate is whole, as GMR writes)
``root_pos``              (T, 3) f64     root body (pelvis) origin in the world, m
``root_rot``              (T, 4) f64     root orientation, body → world, **xyzw** (scipy's order, as GMR writes it)
``dof_pos``               (T, D) f64     joint angles, rad, MuJoCo qpos order (= ``dof_names``)
``local_body_pos``        (T, B, 3) f32  body frame origins with the root at the origin, unrotated (root frame), m
``link_body_list``        list of B str  body names of ``local_body_pos``, MuJoCo depth-first order
``dof_names``             list of D str  joint names (an extension some GMR forks write; GMR itself has none)
``weightless_metadata``   str            our metadata as JSON; GMR ignores it
========================  =============  ===========================================================

Writing: arrays are pickled as ``numpy.ndarray(shape, dtype, buffer)`` so the file loads with
numpy 1.x as well as 2.x (numpy 2's own pickles name ``numpy._core``, unknown to numpy 1).
Reading: :func:`wmlabel.safe_load.load_pickle`, a restricted unpickler that builds only numpy
arrays of plain dtypes and plain Python containers, so a ``.pkl`` from elsewhere cannot run code
when it is imported.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.interop import common as c
from wmlabel.motion import RobotMotion
from wmlabel.safe_load import load_pickle

FORMAT = "gmr-pkl"
EXTENSION = ".pkl"
REQUIRED = ("root_pos", "root_rot", "dof_pos")


class _PortablePickler(pickle.Pickler):
    """Pickles arrays through names numpy 1 and 2 both have: numpy.ndarray, numpy.dtype, bytearray."""

    def reducer_override(self, obj):
        if type(obj) is np.ndarray and obj.dtype.kind in "biuf":
            arr = np.ascontiguousarray(obj)
            return np.ndarray, (arr.shape, arr.dtype.str, bytearray(arr.tobytes()))
        return NotImplemented


def payload(motion: RobotMotion, profile) -> dict:
    order = c.model_joint_order(profile)
    idx = [list(motion.joint_names).index(n) for n in order]
    T = motion.num_frames
    local = motion.replace(root_pos_m=np.zeros((T, 3)), root_quat_wxyz=np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)))
    local_pos, _ = c.body_poses(local, profile)
    fps = int(motion.fps) if float(motion.fps).is_integer() else float(motion.fps)
    return {
        "fps": fps,
        "root_pos": np.asarray(motion.root_pos_m, dtype=np.float64),
        "root_rot": rot.wxyz_to_xyzw(motion.root_quat_wxyz).astype(np.float64),
        "dof_pos": motion.dof_pos_rad[:, idx].astype(np.float64),
        "local_body_pos": local_pos.astype(np.float32),
        "link_body_list": c.body_names(profile),
        "dof_names": c.mjcf_names(order),
        c.METADATA_FIELD: c.metadata_json(motion),
    }


def write(motion: RobotMotion, profile, path: Path) -> Path:
    buf = io.BytesIO()
    _PortablePickler(buf, protocol=4).dump(payload(motion, profile))
    wds.atomic_write_bytes(path, buf.getvalue())
    return path


def read(path: Path, profile, fps: float | None = None) -> c.PeerMotion:
    data = load_pickle(path)  # the restricted unpickler: plain arrays and containers, never code
    if not isinstance(data, dict):
        raise InputError(f"holds a {type(data).__name__}, expected a dict of motion fields", path)
    missing = [k for k in REQUIRED if k not in data or data[k] is None]
    if missing:
        raise InputError(f"lacks the field(s) {missing} of a GMR motion", path)
    if data.get("fps") is not None:
        rate = c.check_fps(data["fps"], path)
    elif fps is not None:
        rate = c.check_fps(fps, path, "--fps")
    else:
        raise InputError("has no field 'fps'; give the frame rate (--fps)", path)
    root_pos = c.as_float_array(data["root_pos"], "root_pos", path, 2, 3)
    root_rot = c.as_float_array(data["root_rot"], "root_rot", path, 2, 4)
    dof_pos = c.as_float_array(data["dof_pos"], "dof_pos", path, 2)
    c.check_frames(path, root_pos=root_pos, root_rot=root_rot, dof_pos=dof_pos)
    quat = rot.xyzw_to_wxyz(c.unit_quaternions(root_rot, "root_rot", path))
    if data.get("local_body_pos") is not None:
        c.as_float_array(data["local_body_pos"], "local_body_pos", path, 3, 3)
    joint_names = None
    for key in ("dof_names", "joint_names"):
        if data.get(key) is not None:
            joint_names = c.names_list(data[key], key, path)
            if len(joint_names) != dof_pos.shape[1]:
                raise InputError(
                    f"joint count mismatch: dof_pos has {dof_pos.shape[1]} columns, "
                    f"field '{key}' {len(joint_names)} names",
                    path,
                )
            break
    return c.PeerMotion(
        fps=rate,
        joint_names=joint_names,
        root_pos_m=root_pos,
        root_quat_wxyz=quat,
        dof_pos_rad=dof_pos,
        metadata=c.parse_metadata(data.get(c.METADATA_FIELD), path),
    )
