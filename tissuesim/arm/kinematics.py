"""Arm kinematics with Pinocchio: forward kinematics, Jacobian, inverse kinematics, palpation plans.

All positions are in the arm's ``base`` frame [m] (for the PSM: the RCM; see
:mod:`tissuesim.frames`). The tool centre point (TCP) is the point that
touches the tissue: the tip frame moved along its +z by the indenter's
length.
"""

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from tissuesim.errors import KinematicsError, UnreachableError


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A plan: times [s] ``(T,)``, joints ``(T, nq)``, TCP path [m] ``(T, 3)`` in the base."""

    t: np.ndarray
    q: np.ndarray
    p_tcp_base: np.ndarray


@dataclass(eq=False)
class Arm:
    """A fixed-base serial arm (Pinocchio model) with a TCP on its tip frame.

    Args:
        name: e.g. ``psm``, ``ur5``.
        model: Pinocchio model built from the arm's URDF (its root = ``base``).
        tip_frame: frame the indenter hangs from.
        tcp_offset: TCP distance [m] along the tip frame's +z.
        home: home joint vector.
        shaft_joints: for an arm whose base origin is a remote centre of
            motion (RCM) that the tool shaft passes through, the joints that
            move the tool through it, insertion (along the shaft) last; empty
            otherwise.
    """

    name: str
    model: pin.Model
    tip_frame: str
    tcp_offset: float = 0.0
    home: np.ndarray | None = None
    shaft_joints: tuple[str, ...] = ()
    data: pin.Data = field(init=False, repr=False)
    tcp_id: int = field(init=False)

    def __post_init__(self) -> None:
        if not self.model.existFrame(self.tip_frame):
            raise KinematicsError(f"arm {self.name!r} has no frame {self.tip_frame!r}")
        tip = self.model.getFrameId(self.tip_frame)
        f = self.model.frames[tip]
        placement = f.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, self.tcp_offset]))
        self.tcp_id = self.model.addFrame(
            pin.Frame("tcp", f.parentJoint, tip, placement, pin.FrameType.OP_FRAME)
        )
        self.data = self.model.createData()
        if self.home is None:
            self.home = pin.neutral(self.model)
        self.home = self.check(self.home)

    # ------------------------------------------------------------- basics
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def rcm(self) -> bool:
        """The base origin is a remote centre of motion (see ``shaft_joints``)."""
        return bool(self.shaft_joints)

    @property
    def shaft_indices(self) -> tuple[int, ...]:
        """Indices (in q) of ``shaft_joints``; the last is the insertion along the shaft."""
        names = list(self.model.names)[1:]
        return tuple(names.index(j) for j in self.shaft_joints)

    @property
    def lower(self) -> np.ndarray:
        return self.model.lowerPositionLimit

    @property
    def upper(self) -> np.ndarray:
        return self.model.upperPositionLimit

    def joint_units(self) -> list[str]:
        """SI unit of every joint coordinate: ``m`` (prismatic) or ``rad``."""
        return [
            "m"
            if "Prismatic" in j.shortname() or j.shortname().startswith("JointModelP")
            else "rad"
            for j in list(self.model.joints)[1:]
        ]

    def check(self, q) -> np.ndarray:
        """``q`` as an array, or :class:`KinematicsError` if its size or limits are wrong."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise KinematicsError(f"arm {self.name!r} has {self.nq} joints, got {q.size} values")
        bad = np.nonzero((q < self.lower - 1e-12) | (q > self.upper + 1e-12))[0]
        if bad.size:
            i = int(bad[0])
            raise KinematicsError(
                f"joint {self.model.names[i + 1]!r} = {q[i]:.6g} is outside its limits "
                f"[{self.lower[i]:.6g}, {self.upper[i]:.6g}]"
            )
        return q

    # ------------------------------------------------------------ forward
    def fk(self, q, frame: str | None = None) -> np.ndarray:
        """``T_base_frame`` (4x4) of the TCP, or of a named frame."""
        q = self.check(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        fid = self.tcp_id if frame is None else self.model.getFrameId(frame)
        return self.data.oMf[fid].homogeneous

    def jacobian(self, q) -> np.ndarray:
        """``J_tcp_base`` (6 x nq): TCP linear [m/s] then angular [rad/s] velocity, base axes."""
        q = self.check(q)
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tcp_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    # ------------------------------------------------------------ inverse
    def ik(
        self,
        p_target_base,
        q0=None,
        R_target_base: np.ndarray | None = None,
        active: tuple[int, ...] | None = None,
        tol: float = 1e-9,
        max_iter: int = 200,
        restarts: int = 10,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Joint vector within limits putting the TCP at ``p_target_base`` [m].

        Damped least squares on the position (and on the orientation when
        ``R_target_base`` is given), clamped to the joint limits at every
        iteration, with a null-space pull towards ``q0``. If a start stalls
        (e.g. against a limit) it restarts from random joint vectors.

        Args:
            active: indices of the joints IK may move (default: all).
            tol: accepted position error [m] (and orientation error [rad]).

        Raises:
            UnreachableError: no start converged; the message gives the
                closest distance found.
        """
        target = np.asarray(p_target_base, dtype=float)
        q0 = self.home if q0 is None else self.check(q0)
        idx = np.arange(self.nq) if active is None else np.asarray(active)
        rng = rng or np.random.default_rng(0)
        best_q, best_err = q0, np.inf
        for attempt in range(restarts + 1):
            q = q0.copy()
            if attempt:
                q[idx] = rng.uniform(self.lower[idx], self.upper[idx])
            q, err = self._dls(q, q0, target, R_target_base, idx, tol, max_iter)
            if err <= tol:
                return q
            if err < best_err:
                best_q, best_err = q, err
        raise UnreachableError(
            f"arm {self.name!r} cannot reach {_fmt(target)} m within its joint limits "
            f"(the closest found: {best_err * 1e3:.3g} mm away, at q = {_fmt(best_q)})"
        )

    def _dls(self, q, q_ref, target, R_target, idx, tol, max_iter) -> tuple[np.ndarray, float]:
        rows = slice(0, 6) if R_target is not None else slice(0, 3)
        err = np.inf
        for _ in range(max_iter):
            T = self.fk(q)
            e = target - T[:3, 3]
            if R_target is not None:
                e = np.concatenate([e, pin.log3(R_target @ T[:3, :3].T)])
            err = float(np.max(np.abs(e)))
            if err <= tol:
                break
            J = self.jacobian(q)[rows][:, idx]
            lam2 = 1e-10 + 1e-4 * min(err, 1e-2) ** 2  # damping shrinks near the solution
            lo, hi = self.lower[idx], self.upper[idx]
            free = np.ones(idx.size, dtype=bool)
            for _ in range(idx.size):  # active set: joints at a limit pushing outwards drop out
                Jf = J * free
                JJt = Jf @ Jf.T + lam2 * np.eye(J.shape[0])
                dq = Jf.T @ np.linalg.solve(JJt, e)
                if err > 1e-6:  # null space: drift towards the reference posture
                    null = np.diag(free.astype(float)) - Jf.T @ np.linalg.solve(JJt, Jf)
                    dq += 0.1 * null @ (q_ref[idx] - q[idx])
                blocked = free & (((q[idx] <= lo) & (dq < 0)) | ((q[idx] >= hi) & (dq > 0)))
                if not blocked.any():
                    break
                free &= ~blocked
            q = q.copy()
            q[idx] = np.clip(q[idx] + dq, lo, hi)
        return q, err

    # ------------------------------------------------------------- plans
    def plan_path(
        self,
        t: np.ndarray,
        p_tcp_base: np.ndarray,
        q0=None,
        active: tuple[int, ...] | None = None,
        keep_orientation: bool = False,
        tol: float = 1e-9,
        stride: int = 10,
    ) -> Trajectory:
        """Joint trajectory putting the TCP at ``p_tcp_base`` [m] ``(T, 3)`` at times ``t`` [s].

        With ``keep_orientation`` the TCP keeps its orientation at ``q0``. IK
        is solved every ``stride`` samples (warm-started), the joints are
        interpolated in between, and every sample is checked by forward
        kinematics: a sample off the path by more than 1e-7 m is solved exactly.

        Raises:
            UnreachableError: a sample of the path cannot be reached.
        """
        path = np.asarray(p_tcp_base, dtype=float)
        q = self.home if q0 is None else self.check(q0)
        R = self.fk(q)[:3, :3] if keep_orientation else None
        # a held point repeats for thousands of samples: each run of equal samples is
        # solved once (the main job's 10 s hold: 12 700 samples, 2 700 distinct)
        starts = np.ones(len(path), dtype=bool)
        starts[1:] = np.any(path[1:] != path[:-1], axis=1)
        ps = path[starts]
        n = ps.shape[0]
        knots = np.unique(np.concatenate([np.arange(0, n, max(stride, 1)), [n - 1]]))
        qk = np.empty((knots.size, self.nq))
        for i, k in enumerate(knots):
            q = self.ik(ps[k], q, R, active, tol=tol, restarts=0 if i else 10)
            qk[i] = q
        qs = np.column_stack([np.interp(np.arange(n), knots, qk[:, j]) for j in range(self.nq)])
        for k in range(n):
            if np.linalg.norm(self.fk(qs[k])[:3, 3] - ps[k]) > 1e-7:
                qs[k] = self.ik(ps[k], qs[k], R, active, tol=tol, restarts=0)
        return Trajectory(np.asarray(t, dtype=float), qs[np.cumsum(starts) - 1], path)

    def plan_palpation(
        self,
        p_surface_base,
        t: np.ndarray,
        depth: np.ndarray,
        direction_base=None,
        q0=None,
    ) -> Trajectory:
        """Press the TCP into the surface point ``p_surface_base`` [m] by ``depth(t)`` [m].

        For an RCM arm (the PSM) the motion is along the tool shaft, through
        the RCM: the direction is from the RCM to the surface point, only the
        outer yaw, pitch and insertion move, and the wrist stays straight.
        Other arms move along ``direction_base`` (default: the TCP's own +z
        at ``q0``) keeping the TCP's orientation. Negative depths are above
        the surface (approach).
        """
        p_s = np.asarray(p_surface_base, dtype=float)
        if direction_base is None:
            q_start = self.home if q0 is None else self.check(q0)
            direction_base = p_s / np.linalg.norm(p_s) if self.rcm else self.fk(q_start)[:3, 2]
        u = np.asarray(direction_base, dtype=float)
        u = u / np.linalg.norm(u)
        return self.plan_tcp(t, p_s + np.asarray(depth, dtype=float)[:, None] * u, q0)

    def plan_tcp(self, t: np.ndarray, p_tcp_base: np.ndarray, q0=None) -> Trajectory:
        """The TCP along the path ``p_tcp_base`` [m] ``(T, 3)`` at times ``t`` [s], as a tool
        moves: an RCM arm keeps its wrist straight (the shaft through the RCM; only the
        outer yaw, pitch and insertion move), other arms keep the TCP's orientation at
        ``q0`` (default: home)."""
        q_start = (self.home if q0 is None else self.check(q0)).copy()
        if self.rcm:
            shaft = self.shaft_indices
            wrist = np.setdiff1d(np.arange(self.nq), shaft)
            q_start[wrist] = 0.0
            return self.plan_path(t, p_tcp_base, q_start, active=shaft)
        return self.plan_path(t, p_tcp_base, q_start, keep_orientation=True)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in np.atleast_1d(v)) + ")"
