"""One simulated G1 in its scene: model building, PD actuation, randomisation, stepping, terrain rays.

PD control lives in MuJoCo's actuators: each motor actuator of the robot is turned into a position
servo, force = g·(Kp·(q* − q) − Kd·q̇) with g = motor strength × torque gate, clamped by the joint's
effort limit (``actuatorfrcrange``). ``ctrl`` then holds the target angle q*. Keeping PD inside the
model lets MuJoCo's threaded ``rollout`` step several physics steps per call with no Python in between,
and the integrator ``implicitfast`` treats the Kd term implicitly (stable at 5 ms).
"""

from __future__ import annotations

import mujoco
import numpy as np

from wmlabel.scene import Scene, build_spec

from .config import EnvConfig


def build_sim_model(profile, scene: Scene | None, cfg: EnvConfig) -> mujoco.MjModel:
    """The robot in ``scene`` with PD-servo actuators, timestep ``cfg.sim_dt_s``, integrator implicitfast,
    solver settings of ``cfg.physics``."""
    spec = build_spec(profile, scene)
    if cfg.physics.foot_geoms == "box":
        _feet_as_boxes(spec, profile)
    model = spec.compile()
    model.opt.timestep = cfg.sim_dt_s
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ph = cfg.physics
    model.opt.iterations = ph.iterations
    model.opt.ls_iterations = ph.ls_iterations
    model.opt.tolerance = ph.tolerance
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if ph.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    if not ph.foot_box_contacts:
        _feet_touch_ground_only(model, profile)
    act = actuator_ids(model, profile)
    model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_ctrllimited[act] = 0  # ctrl is an angle now; the effort clamp is the joint's actuatorfrcrange
    set_pd_gains(model, act, profile.kp_nm_rad, profile.kd_nm_s_rad)
    return model


def _feet_as_boxes(spec: mujoco.MjSpec, profile) -> None:
    """Replace each foot's sole capsules by one box spanning them (same footprint and sole height).

    Seven capsules flat on the ground make up to 14 contacts per foot (two per capsule, at the segment's end
    points), a box at most 4 (its corners), so the constraint solver handles ~3x fewer rows. The box's sole is
    the rectangle bounding the capsules' contact points, at their height: the support polygon — what balance
    and the sit depend on — grows only by the corners the capsules' rounded outline cuts off. The feet's masses
    and inertias are the bodies' ``inertial`` elements, not derived from the geoms, so they do not change."""
    compiled = spec.compile()
    for foot in profile.foot_bodies:
        bid = compiled.body(foot).id
        caps = [
            g
            for g in range(compiled.ngeom)
            if compiled.geom_bodyid[g] == bid
            and compiled.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            and compiled.geom_contype[g] > 0
        ]
        if not caps:
            continue
        pts = []
        for g in caps:
            axis = np.zeros(3)
            mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, compiled.geom_size[g, 1]]), compiled.geom_quat[g])
            r = compiled.geom_size[g, 0]
            for end in (compiled.geom_pos[g] + axis, compiled.geom_pos[g] - axis):
                # A flat capsule touches the ground at its segment's end points, r below the axis: the box
                # spans those points in x and y (not inflated by r) and reaches r below the axis in z.
                pts += [end - [0.0, 0.0, r], end + [0.0, 0.0, r]]
        lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
        template = spec.geom(compiled.geom(caps[0]).name)
        body = spec.body(foot)
        for g in caps:
            spec.delete(spec.geom(compiled.geom(g).name))
        body.add_geom(
            name=f"{foot}_sole_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=(lo + hi) / 2,
            size=(hi - lo) / 2,
            contype=template.contype,
            conaffinity=template.conaffinity,
            condim=template.condim,
            friction=template.friction,
            priority=template.priority,
            solref=template.solref,
            solimp=template.solimp,
            margin=template.margin,
            group=template.group,
            rgba=template.rgba,
            mass=0.0,
        )


def _feet_touch_ground_only(model: mujoco.MjModel, profile) -> None:
    """Collision bits so that the foot geoms touch the ground plane but no scene box: robot geoms have
    contype 1 / conaffinity 2, world geoms 2 / 1; feet become 4 / 0 and the ground's conaffinity gains 4
    (MuJoCo collides a pair when contype_a & conaffinity_b or contype_b & conaffinity_a)."""
    feet = [model.body(b).id for b in profile.foot_bodies]
    fg = np.isin(model.geom_bodyid, feet) & (model.geom_contype > 0)
    model.geom_contype[fg] = 4
    model.geom_conaffinity[fg] = 0
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    model.geom_conaffinity[ground] |= 4


def actuator_ids(model: mujoco.MjModel, profile) -> np.ndarray:
    """(K,) actuator id of each profile joint in ``model`` (actuators are named after their joints)."""
    return np.array([model.actuator(n).id for n in profile.joint_names], dtype=np.int64)


def set_pd_gains(model: mujoco.MjModel, act: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
    """Write effective gains: force = kp·(ctrl − q) − kd·q̇ (kp, kd already include strength and gate)."""
    model.actuator_gainprm[act, 0] = kp
    model.actuator_biasprm[act, 0] = 0.0
    model.actuator_biasprm[act, 1] = -kp
    model.actuator_biasprm[act, 2] = -kd


def scene_only_model(scene: Scene | None) -> mujoco.MjModel:
    """Ground and boxes alone, for terrain ray casts that cannot hit the robot."""
    return build_spec(None, scene, robot_spec=mujoco.MjSpec()).compile()


class HeightMap:
    """Terrain height z(x, y) of the scene's top surface, by vertical ray casts (``mj_ray``).

    The scene is static, so rays are cast once onto a grid of ``resolution_m`` covering ``bounds``
    and looked up bilinearly afterwards (vectorised over environments); points outside the grid are
    cast directly. Ground plane at z = 0; a ray with no hit reads ``-inf`` → caller clips.
    """

    def __init__(self, scene: Scene | None, bounds_xy_m: tuple[float, float, float, float], resolution_m: float = 0.02):
        self.model = scene_only_model(scene)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)
        self.top_m = 5.0 + max([b.top_height_m() for b in (scene.boxes if scene else [])] + [0.0])
        x0, x1, y0, y1 = bounds_xy_m
        self.res = float(resolution_m)
        self.x0, self.y0 = x0, y0
        nx = int(np.ceil((x1 - x0) / self.res)) + 1
        ny = int(np.ceil((y1 - y0) / self.res)) + 1
        xs = x0 + np.arange(nx) * self.res
        ys = y0 + np.arange(ny) * self.res
        self.grid = np.empty((nx, ny))
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                self.grid[i, j] = self.cast(x, y)

    def cast(self, x: float, y: float) -> float:
        """One vertical ray from above the scene: the height of the first surface hit (m), -inf if none."""
        gid = np.zeros(1, dtype=np.int32)
        d = mujoco.mj_ray(
            self.model, self.data, np.array([x, y, self.top_m]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid
        )
        return self.top_m - d if d >= 0 else -np.inf

    def __call__(self, xy_m: np.ndarray) -> np.ndarray:
        """Heights (m) at (..., 2) world points."""
        xy = np.asarray(xy_m, dtype=np.float64)
        flat = xy.reshape(-1, 2)
        fx = (flat[:, 0] - self.x0) / self.res
        fy = (flat[:, 1] - self.y0) / self.res
        nx, ny = self.grid.shape
        inside = (fx >= 0) & (fy >= 0) & (fx <= nx - 1) & (fy <= ny - 1)
        out = np.empty(len(flat))
        i = np.clip(np.floor(fx).astype(int), 0, nx - 2)
        j = np.clip(np.floor(fy).astype(int), 0, ny - 2)
        tx, ty = np.clip(fx - i, 0, 1), np.clip(fy - j, 0, 1)
        g = self.grid
        # Box edges are steps; bilinear blending would invent slopes, so take the nearest cell instead.
        ii = np.where(tx < 0.5, i, i + 1)
        jj = np.where(ty < 0.5, j, j + 1)
        out[inside] = g[ii[inside], jj[inside]]
        for k in np.nonzero(~inside)[0]:
            out[k] = self.cast(flat[k, 0], flat[k, 1])
        return out.reshape(xy.shape[:-1])


class TrackingSim:
    """A single environment's physics: its own MjModel copy (randomised) and MjData."""

    def __init__(self, base_model: mujoco.MjModel, profile, cfg: EnvConfig):
        self.model = _copy_model(base_model)
        self.data = mujoco.MjData(self.model)
        self.profile = profile
        self.cfg = cfg
        self.act = actuator_ids(self.model, profile)
        self.qpos_adr = np.array([self.model.joint(n).qposadr[0] for n in profile.joint_names])
        self.dof_adr = np.array([self.model.joint(n).dofadr[0] for n in profile.joint_names])
        self.nominal = {
            "body_mass": base_model.body_mass.copy(),
            "body_inertia": base_model.body_inertia.copy(),
            "body_ipos": base_model.body_ipos.copy(),
            "geom_friction": base_model.geom_friction.copy(),
        }
        self.push_body = self.model.body(cfg.pushes.body).id
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state_size = mujoco.mj_stateSize(self.model, self.state_spec)

    # ----------------------------------------------------------- parameters
    def apply_randomization(
        self, mass_scale: np.ndarray, com_offset_m: np.ndarray, com_bodies: np.ndarray, friction: float
    ) -> None:
        """Link masses (and inertias) scaled, CoM of ``com_bodies`` shifted, every geom's sliding friction set."""
        m, nom = self.model, self.nominal
        m.body_mass[:] = nom["body_mass"] * mass_scale
        m.body_inertia[:] = nom["body_inertia"] * mass_scale[:, None]
        m.body_ipos[:] = nom["body_ipos"]
        m.body_ipos[com_bodies] += com_offset_m
        # MuJoCo combines two geoms' friction by the maximum, so the robot's geoms take the same value.
        m.geom_friction[:, 0] = friction

    def set_gains(self, kp: np.ndarray, kd: np.ndarray) -> None:
        set_pd_gains(self.model, self.act, kp, kd)

    # ------------------------------------------------------------ state
    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def get_state(self) -> np.ndarray:
        s = np.empty(self.state_size)
        mujoco.mj_getState(self.model, self.data, s, self.state_spec)
        return s

    def load_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, self.state_spec)

    def step(self, targets: np.ndarray, wrench: np.ndarray) -> None:
        """``len(targets)`` physics steps, target angles (rad, profile order) per step, a world wrench (6,)
        (force N, torque N m) on the push body; then kinematics."""
        d = self.data
        d.xfrc_applied[self.push_body] = wrench
        for k in range(len(targets)):
            d.ctrl[self.act] = targets[k]
            mujoco.mj_step(self.model, d)
        mujoco.mj_kinematics(self.model, d)


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.copy(model)
