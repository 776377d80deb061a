"""Robot profiles: one MJCF model plus the facts the pipeline needs about it.

A profile is described by a small TOML file (joint order, locked joints, waist joint, feet, motors,
default pose) next to an MJCF. The joint order of the TOML is the joint order of every array the
project writes for that robot. Joints of the MJCF that the profile locks are removed with
``mujoco.MjSpec`` (their bodies become welded to the parent at angle 0), so the compiled model's
hinge joints are exactly the profile's joints, in the MJCF's tree order; :attr:`RobotProfile.qpos_adr`
maps profile order onto it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from wmlabel.errors import InputError
from wmlabel.tomlfile import read_toml


@dataclass(frozen=True)
class FootSpec:
    body: str
    sole_geoms: tuple[str, ...]


@dataclass(frozen=True)
class MotorSpec:
    armature_kg_m2: float
    effort_nm: float
    velocity_rad_s: float


@dataclass(frozen=True)
class RobotProfile:
    """A robot as the pipeline sees it. Build one with :func:`load_profile`, never by hand."""

    name: str
    mjcf_path: Path
    toml_path: Path
    description: str
    joint_names: tuple[str, ...]
    locked_joints: tuple[str, ...]
    waist_joint: str
    root_body: str
    default_root_height_m: float
    feet: dict[str, FootSpec]
    default_pose: dict[str, float]
    motors: dict[str, MotorSpec]
    joint_motors: dict[str, tuple[str, float]]
    retarget_config_path: Path | None
    raw: dict = field(repr=False, default_factory=dict)

    # ------------------------------------------------------------------ model
    @property
    def num_dof(self) -> int:
        return len(self.joint_names)

    def make_spec(self) -> mujoco.MjSpec:
        """The robot as an editable MjSpec, locked joints (and their actuators) removed.

        Scenes are added to a copy of this spec (see ``wmlabel.scene``)."""
        spec = mujoco.MjSpec.from_file(str(self.mjcf_path))
        for name in self.locked_joints:
            act = _find(spec.actuators, name, by_target=True)
            if act is not None:
                spec.delete(act)
            spec.delete(spec.joint(name))
        return spec

    @functools.cached_property
    def model(self) -> mujoco.MjModel:
        """The compiled robot alone (ground not included)."""
        return self.make_spec().compile()

    @functools.cached_property
    def qpos_adr(self) -> np.ndarray:
        """(K,) index into ``qpos`` of each profile joint, in profile order."""
        return np.array([self.model.joint(n).qposadr[0] for n in self.joint_names], dtype=np.int64)

    @functools.cached_property
    def dof_adr(self) -> np.ndarray:
        """(K,) index into ``qvel`` of each profile joint, in profile order."""
        return np.array([self.model.joint(n).dofadr[0] for n in self.joint_names], dtype=np.int64)

    @functools.cached_property
    def actuator_ids(self) -> np.ndarray:
        """(K,) actuator id driving each profile joint."""
        m = self.model
        by_joint = {m.joint(int(m.actuator_trnid[a, 0])).name: a for a in range(m.nu)}
        return np.array([by_joint[n] for n in self.joint_names], dtype=np.int64)

    # ------------------------------------------------------------ per joint
    @functools.cached_property
    def joint_limits_rad(self) -> np.ndarray:
        """(K, 2) lower/upper position limits in rad, profile order."""
        return np.array([self.model.joint(n).range for n in self.joint_names], dtype=np.float64)

    def _motor_field(self, attr: str) -> np.ndarray:
        out = []
        for n in self.joint_names:
            if n not in self.joint_motors:
                raise InputError(
                    f"profile gives no motor for joint '{n}' (needed for gains and limits)", self.toml_path
                )
            motor, mult = self.joint_motors[n]
            value = getattr(self.motors[motor], attr)
            # A linkage of two motors doubles armature and effort, not speed.
            out.append(value * (mult if attr != "velocity_rad_s" else 1.0))
        return np.array(out, dtype=np.float64)

    @functools.cached_property
    def armature_kg_m2(self) -> np.ndarray:
        return self._motor_field("armature_kg_m2")

    @functools.cached_property
    def effort_limit_nm(self) -> np.ndarray:
        return self._motor_field("effort_nm")

    @functools.cached_property
    def velocity_limit_rad_s(self) -> np.ndarray:
        return self._motor_field("velocity_rad_s")

    @functools.cached_property
    def kp_nm_rad(self) -> np.ndarray:
        """Kp = armature · ω², ω = 2π · 10 Hz (the reference's natural frequency)."""
        omega = 2.0 * math.pi * 10.0
        return self.armature_kg_m2 * omega**2

    @functools.cached_property
    def kd_nm_s_rad(self) -> np.ndarray:
        """Kd = 2 · ζ · armature · ω with damping ratio ζ = 2."""
        omega = 2.0 * math.pi * 10.0
        return 2.0 * 2.0 * self.armature_kg_m2 * omega

    @functools.cached_property
    def default_pose_rad(self) -> np.ndarray:
        return np.array([self.default_pose.get(n, 0.0) for n in self.joint_names], dtype=np.float64)

    def default_qpos(self) -> np.ndarray:
        """Full ``qpos`` of the default standing pose, root at the default height, identity orientation."""
        q = self.model.qpos0.copy()
        q[0:3] = (0.0, 0.0, self.default_root_height_m)
        q[3:7] = (1.0, 0.0, 0.0, 0.0)
        q[self.qpos_adr] = self.default_pose_rad
        return q

    def qpos_from(self, root_pos_m: np.ndarray, root_quat_wxyz: np.ndarray, dof_pos_rad: np.ndarray) -> np.ndarray:
        """(T, nq) qpos from root pose and joint angles in profile order (T may be absent)."""
        root_pos_m = np.asarray(root_pos_m, dtype=np.float64)
        single = root_pos_m.ndim == 1
        rp = np.atleast_2d(root_pos_m)
        q = np.repeat(self.model.qpos0[None], len(rp), axis=0)
        q[:, 0:3] = rp
        q[:, 3:7] = np.atleast_2d(root_quat_wxyz)
        q[:, self.qpos_adr] = np.atleast_2d(dof_pos_rad)
        return q[0] if single else q

    # --------------------------------------------------------- kinematic tree
    @functools.cached_property
    def joint_parent(self) -> dict[str, str | None]:
        """Parent joint of each profile joint in the kinematic tree (None under the root)."""
        m = self.model
        parents: dict[str, str | None] = {}
        for n in self.joint_names:
            body = int(m.joint(n).bodyid[0])
            parents[n] = self._first_joint_above(int(m.body_parentid[body]))
        return parents

    def _first_joint_above(self, body: int) -> str | None:
        """The profile joint of ``body`` or of its nearest ancestor that has one (None at the root)."""
        m = self.model
        names = set(self.joint_names)
        while body > 0:
            for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
                if m.joint(j).name in names:
                    return m.joint(j).name
            body = int(m.body_parentid[body])
        return None

    def joint_of_body(self, body_name: str) -> str | None:
        """The joint that moves ``body_name``: its own or the nearest ancestor's (None for the root body)."""
        return self._first_joint_above(self.model.body(body_name).id)

    def chain_to_root(self, joint: str | None) -> list[str]:
        """Joints from ``joint`` up to the root, ``joint`` first."""
        out = []
        while joint is not None:
            out.append(joint)
            joint = self.joint_parent[joint]
        return out

    def tree_path(self, joint_a: str, joint_b: str) -> list[str]:
        """Joints on the tree path between two joints, both ends included, ``joint_a`` first."""
        up_a = self.chain_to_root(joint_a)
        up_b = self.chain_to_root(joint_b)
        common = next((j for j in up_a if j in set(up_b)), None)
        if common is None:  # different subtrees of the root: the path goes through the root body
            return up_a + list(reversed(up_b))
        a_part = up_a[: up_a.index(common) + 1]
        b_part = up_b[: up_b.index(common)]
        return a_part + list(reversed(b_part))

    # -------------------------------------------------------------- contacts
    @functools.cached_property
    def body_names(self) -> tuple[str, ...]:
        m = self.model
        return tuple(m.body(i).name for i in range(1, m.nbody))

    @functools.cached_property
    def foot_bodies(self) -> tuple[str, ...]:
        return tuple(f.body for f in self.feet.values())

    @functools.cached_property
    def sole_geoms(self) -> tuple[str, ...]:
        return tuple(g for f in self.feet.values() for g in f.sole_geoms)

    @functools.cached_property
    def contact_bodies(self) -> tuple[str, ...]:
        """Bodies with collision geometry: those that may touch the scene."""
        m = self.model
        bodies = []
        for g in range(m.ngeom):
            if m.geom_contype[g] or m.geom_conaffinity[g]:
                name = m.body(int(m.geom_bodyid[g])).name
                if name not in bodies:
                    bodies.append(name)
        return tuple(bodies)

    @functools.cached_property
    def total_mass_kg(self) -> float:
        return float(np.sum(self.model.body_mass))


def _find(seq, name: str, by_target: bool = False):
    for el in seq:
        if el.name == name or (by_target and getattr(el, "target", None) == name):
            return el
    return None


def load_profile(toml_path: str | Path, mjcf_path: str | Path | None = None) -> RobotProfile:
    """Read a profile TOML (paths inside it are relative to the TOML) and check it against its MJCF."""
    toml_path = Path(toml_path)
    raw = read_toml(toml_path, "profile file")
    for key in ("name", "joint_order", "waist_joint", "feet"):
        if key not in raw:
            raise InputError(f"profile lacks the key '{key}'", toml_path)
    base = toml_path.parent
    mjcf = Path(mjcf_path) if mjcf_path is not None else base / raw.get("mjcf", "")
    if not mjcf.is_file():
        raise InputError(f"MJCF '{mjcf}' not found", toml_path)
    motors = {k: MotorSpec(**v) for k, v in raw.get("motors", {}).items()}
    joint_motors = {k: (str(v[0]), float(v[1])) for k, v in raw.get("joint_motors", {}).items()}
    rc = raw.get("retarget_config")
    profile = RobotProfile(
        name=raw["name"],
        mjcf_path=mjcf.resolve(),
        toml_path=toml_path.resolve(),
        description=raw.get("description", ""),
        joint_names=tuple(raw["joint_order"]),
        locked_joints=tuple(raw.get("locked_joints", [])),
        waist_joint=raw["waist_joint"],
        root_body=raw.get("root_body", "pelvis"),
        default_root_height_m=float(raw.get("default_root_height_m", 1.0)),
        feet={
            side: FootSpec(body=f["body"], sole_geoms=tuple(f.get("sole_geoms", []))) for side, f in raw["feet"].items()
        },
        default_pose={k: float(v) for k, v in raw.get("default_pose_rad", {}).items()},
        motors=motors,
        joint_motors=joint_motors,
        retarget_config_path=(base / rc).resolve() if rc else None,
        raw=raw,
    )
    _validate(profile)
    return profile


def _validate(p: RobotProfile) -> None:
    try:
        m = p.model
    except Exception as exc:  # mujoco raises ValueError with the compiler's message
        raise InputError(f"MJCF does not compile: {exc}", p.mjcf_path) from None
    hinge = [
        m.joint(j).name
        for j in range(m.njnt)
        if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    ]
    if sorted(hinge) != sorted(p.joint_names):
        missing = sorted(set(p.joint_names) - set(hinge))
        extra = sorted(set(hinge) - set(p.joint_names))
        raise InputError(
            f"joint_order does not match the model's joints (missing {missing}, not listed {extra})", p.toml_path
        )
    if len(set(p.joint_names)) != len(p.joint_names):
        raise InputError("joint_order names a joint twice", p.toml_path)
    if p.waist_joint not in p.joint_names:
        raise InputError(f"waist_joint '{p.waist_joint}' is not in joint_order", p.toml_path)
    for side, foot in p.feet.items():
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot.body) < 0:
            raise InputError(f"foot '{side}': body '{foot.body}' not in the model", p.toml_path)
        for g in foot.sole_geoms:
            if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) < 0:
                raise InputError(f"foot '{side}': sole geom '{g}' not in the model", p.toml_path)
    if p.joint_motors:
        missing = [n for n in p.joint_names if n not in p.joint_motors]
        if missing:
            raise InputError(f"joint_motors lacks {missing}", p.toml_path)
        unknown = sorted({mo for mo, _ in p.joint_motors.values()} - set(p.motors))
        if unknown:
            raise InputError(f"joint_motors names unknown motors {unknown}", p.toml_path)
