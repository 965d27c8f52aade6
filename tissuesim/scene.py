"""Palpation scenes composed by code (dm_control.mjcf): world + arm + indenter + tissue patch.

MuJoCo compiles the composition through its model spec (``mujoco.MjSpec``, parsed
from dm_control's MJCF), to which a tissue adds the parts too many for dm_control
(the MuJoCo-contact tissue's nodes); an export is that spec's MJCF.

The world (``scenes/palpation.xml``) gets an arm attached at its ``arm_mount``
site, placed so that at the arm's home posture the indenter's contact point is
``clearance`` above the patch centre, pointing down; the indenter is attached
at the arm's ``attachment`` site. Attached names are prefixed (``psm/``,
``indenter/``). Contact filtering: the indenter (contype 1, conaffinity 0)
touches the tissue and the floor (contype 0, conaffinity 1); tissue never
touches tissue or floor; the arm touches nothing.
"""

import ctypes
import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")  # never rendered through dm_control
from dm_control import mjcf  # noqa: E402

from tissuesim import arm as arms  # noqa: E402
from tissuesim.arm.kinematics import Arm  # noqa: E402
from tissuesim.errors import SceneError  # noqa: E402
from tissuesim.frames import quat_wxyz  # noqa: E402
from tissuesim.indenters import Indenter, indenter_mjcf  # noqa: E402
from tissuesim.paths import SCENES_PATH  # noqa: E402
from tissuesim.tissue import (  # noqa: E402
    DEFAULT_CONTACT,
    PATCH_SIDE,
    GridSpec,
    check_contact,
    tissue_class,
)

WORLD = SCENES_PATH / "palpation.xml"
PATCH_DEPTH = 0.03  # [m] thickness of the placeholder block under the surface
MOCAP = arms.MOCAP
R_DOWN = np.diag([1.0, -1.0, -1.0])  # indenter +z (pressing direction) along world -z


@dataclass(frozen=True)
class SceneSpec:
    """What to build.

    Attributes:
        arm: ``psm``, ``ur5``, ``panda`` (see :data:`tissuesim.arm.ARMS`) or
            ``mocap`` (a kinematic indenter, no arm).
        indenter: the indenter's shape.
        patch_size: tissue patch side lengths (x, y) [m]; taken from ``grid``
            when there is one.
        patch_center: patch centre (x, y) in the world [m].
        clearance: contact point's height above the surface at home [m].
        grid: the distributed tissue's surface grid; None keeps the
            placeholder block.
        contact: how the tissue meets the indenter, a key of
            :data:`tissuesim.tissue.CONTACT_MODES` (``tissue``: it solves its
            own contact; ``mujoco``: nodes touched by MuJoCo's contact).
    """

    arm: str = "psm"
    indenter: Indenter = field(default_factory=Indenter)
    patch_size: tuple[float, float] = (PATCH_SIDE, PATCH_SIDE)
    patch_center: tuple[float, float] = (0.0, 0.0)
    clearance: float = 0.005
    grid: GridSpec | None = None
    contact: str = DEFAULT_CONTACT

    def _check_layer(self) -> None:
        """The layer needs the tissue's own contact and an indenter inside the patch: the
        layer beyond the patch carries no load, so a wider indenter is a punch the patch's
        size whose edge is the patch's (docs/layer.md)."""
        if self.contact != "tissue":
            raise SceneError("the layer coupling needs the tissue's own contact (--contact tissue)")
        ind = self.indenter  # a sphere's footprint depends on the depth: the run reports it
        width = ind.size  # a flat punch's side, a wedge's length
        if ind.kind != "sphere" and width >= min(self.patch_size):
            raise SceneError(
                f"with the layer coupling the indenter must fit inside the patch (the layer "
                f"beyond it carries no load): the {width * 1e3:g} mm {ind.kind} indenter is not "
                f"smaller than the {min(self.patch_size) * 1e3:g} mm patch; use a smaller "
                "indenter or a larger patch (--cell, --grid)"
            )

    def __post_init__(self) -> None:
        check_contact(self.contact)
        if self.arm != MOCAP:
            arms.spec_of(self.arm)
        if self.grid is not None:
            object.__setattr__(self, "patch_size", self.grid.size)
            if self.grid.coupling == "layer":
                self._check_layer()
        if not all(1e-4 <= s <= 0.5 for s in self.patch_size):
            raise SceneError(
                f"patch sides must be between 0.1 mm and 500 mm, got {self.patch_size} m"
            )
        if not 0.0 <= self.clearance <= 0.1:
            raise SceneError(f"clearance must be between 0 and 100 mm, got {self.clearance} m")


@dataclass(eq=False)
class Scene:
    """A composed scene.

    Attributes:
        root: the composed MJCF.
        spec: what it was built from.
        arm: kinematics of the arm, TCP at the indenter's contact point.
        T_world_base: pose of the arm's base in the world (4x4).
        prefix: name prefix of the arm's elements (``psm/``...).
    """

    root: mjcf.RootElement
    spec: SceneSpec
    arm: Arm | None
    T_world_base: np.ndarray
    prefix: str

    @property
    def ft_site(self) -> str:
        """MuJoCo name of the force/torque sensor site at the indenter's attachment."""
        return f"{self.prefix}indenter/ft"

    @property
    def face_geom(self) -> str:
        """MuJoCo name of the indenter's working geom."""
        return f"{self.prefix}indenter/face"

    def set_mocap_depth(self, model: mujoco.MjModel, data: mujoco.MjData, depth: float) -> None:
        """Kinematic indenter: contact point ``depth`` [m] below the patch centre."""
        data.mocap_pos[0] = [*self.spec.patch_center, self.spec.indenter.length - depth]

    @property
    def p_surface_world(self) -> np.ndarray:
        """The patch centre on the surface [m]."""
        return np.array([*self.spec.patch_center, 0.0])

    def to_base(self, p_world) -> np.ndarray:
        """World point [m] in the arm's base frame."""
        T = self.T_world_base
        return T[:3, :3].T @ (np.asarray(p_world, dtype=float) - T[:3, 3])

    @property
    def tcp_site(self) -> str:
        """MuJoCo name of the indenter's contact-point site."""
        return f"{self.prefix}indenter/tcp"

    def mjspec(self) -> mujoco.MjSpec:
        """MuJoCo's model spec of the composed scene, tissue grid included (a new one each
        call: it reads the composition as it is)."""
        spec = mujoco.MjSpec.from_string(self.root.to_xml_string(), assets=self.root.get_assets())
        if self.spec.grid is not None:
            tissue_class(self.spec.contact).finish_spec(spec, self)
        return spec

    def xml(self) -> str:
        """The composed MJCF text, tissue grid included: it compiles to :meth:`compile`'s
        model."""
        return exact_xml(self.mjspec())

    def tissue(self, model: mujoco.MjModel, tissue):
        """The scene's distributed tissue on the compiled ``model``: specific (per m^2)
        parameters or a per-node network (a :class:`tissuesim.tissue.base.Tissue`)."""
        if self.spec.grid is None:
            raise SceneError("this scene has no tissue grid (SceneSpec.grid)")
        return tissue_class(self.spec.contact).from_scene(self, model, tissue)

    def compile(self) -> mujoco.MjModel:
        return self.mjspec().compile()

    def joint_names(self) -> list[str]:
        """MuJoCo names of the arm's joints (and of their actuators), in Pinocchio's order."""
        if self.arm is None:
            return []
        return [self.prefix + n for n in list(self.arm.model.names)[1 : self.arm.nq + 1]]

    def reset_home(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Arm at home, servos commanding home, everything at rest; kinematics updated."""
        mujoco.mj_resetData(model, data)
        if self.arm is None:
            self.set_mocap_depth(model, data, -self.spec.clearance)
        home = [] if self.arm is None else self.arm.home
        for name, q in zip(self.joint_names(), home, strict=True):
            data.qpos[model.joint(name).qposadr[0]] = q
            data.ctrl[model.actuator(name).id] = q
        mujoco.mj_forward(model, data)

    def export(self, path: str | Path) -> Path:
        """Write the composed MJCF and its assets into ``path``'s folder, atomically, once
        MuJoCo has compiled it (what MuJoCo cannot load is refused: ValueError)."""
        from tissuesim.outputs import atomic_path

        path = Path(path)
        assets = self.root.get_assets()
        spec = self.mjspec()
        spec.compile()
        with atomic_path(path) as tmp:
            tmp.write_text(exact_xml(spec))
        for name, payload in assets.items():  # meshes or textures from files, if any
            with atomic_path(path.parent / name) as tmp:
                tmp.write_bytes(payload)
        return path


@functools.cache
def _xml_precision_hook():
    """libmujoco's (get, set) of the XML writer's significant digits, or None if absent."""
    try:
        folder = Path(mujoco.__file__).parent
        names = ("libmujoco.so.*", "libmujoco.*.dylib", "mujoco.dll")
        lib = ctypes.CDLL(str(next(p for n in names for p in folder.glob(n))))
        get, set_ = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    except (StopIteration, OSError, AttributeError):
        return None
    get.argtypes, get.restype = [], ctypes.c_int
    set_.argtypes, set_.restype = [ctypes.c_int], None
    return get, set_


def exact_xml(spec: mujoco.MjSpec) -> str:
    """``spec``'s MJCF with every number in 17 significant digits, which read back as the
    same double. MuJoCo's writer prints 6 by default (an export's masses and control
    ranges were off by up to 3e-6 of their values, measured); only its exported but
    private, thread-local precision hook raises that. Without the hook: MuJoCo's 6
    digits (tests/test_scene.py notices)."""
    hook = _xml_precision_hook()
    if hook is None:
        return spec.to_xml()
    get, set_ = hook
    before = get()
    set_(17)
    try:
        return spec.to_xml()
    finally:
        set_(before)


def world_timestep() -> float:
    """The physics step of the palpation world [s] (its MJCF ``option``: the one source)."""
    return float(mjcf.from_path(str(WORLD)).option.timestep)


def build(spec: SceneSpec | None = None) -> Scene:
    """Compose the scene ``spec`` describes."""
    spec = spec or SceneSpec()
    world = mjcf.from_path(str(WORLD))
    sx, sy = spec.patch_size
    patch = world.find("geom", "patch")
    patch.size = [sx / 2, sy / 2, PATCH_DEPTH / 2]
    world.find("body", "tissue").pos = [*spec.patch_center, 0.0]
    patch.pos = [0.0, 0.0, -PATCH_DEPTH / 2]

    ind_root = indenter_mjcf(spec.indenter)
    ind_root.model = "indenter"
    face = ind_root.find("geom", "face")
    face.contype, face.conaffinity = 1, 0
    ind_root.find("body", "indenter").gravcomp = 1  # the arm's controller carries its tool too
    T = np.eye(4)
    if spec.arm == MOCAP:
        L = spec.indenter.length
        mocap = world.worldbody.add(
            "body",
            name="mocap",
            mocap=True,
            quat=quat_wxyz(R_DOWN),
            pos=[*spec.patch_center, spec.clearance + L],
        )
        mocap.add("site", name="attachment", size=[0.001]).attach(ind_root)
        kin, prefix = None, ""
    else:
        kin = arms.load(spec.arm, spec.indenter.length)
        # base placed so that at home the TCP is `clearance` above the patch centre
        p_tcp_base = kin.fk(kin.home)[:3, 3]
        R_world_base = np.eye(3)
        p_world_base = np.array([*spec.patch_center, spec.clearance]) - R_world_base @ p_tcp_base
        mount = world.find("site", "arm_mount")
        mount.pos = p_world_base
        mount.quat = quat_wxyz(R_world_base)
        arm_root = mjcf.from_xml_string(arms.mjcf_text(spec.arm))
        for key in list(arm_root.keyframe.key):  # the scene's state is set by Scene.reset_home
            key.remove()
        mount.attach(arm_root)
        arm_root.find("site", "attachment").attach(ind_root)
        T[:3, :3], T[:3, 3] = R_world_base, p_world_base
        prefix = f"{arm_root.model}/"
    ft = ind_root.find("site", "ft")
    world.sensor.add("force", name="ft_force", site=ft)
    world.sensor.add("torque", name="ft_torque", site=ft)
    scene = Scene(world, spec, kin, T, prefix=prefix)
    if spec.grid is not None:  # the placeholder block gives way to the tissue's own parts
        patch.remove()
        tissue_class(spec.contact).insert_mjcf(world, scene)
    return scene
