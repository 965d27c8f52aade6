"""Independent finite-element reference: indentation of a linear viscoelastic layer.

Axisymmetric (r, z) small-strain linear viscoelasticity solved with scikit-fem. This module is a
test reference only and deliberately shares no code (and no formulas) with ``tissuesim``; it
imports nothing from it.

Problem
-------
A layer of thickness ``h`` [m] occupies ``0 <= r <= r_out``, ``-h <= z <= 0`` (surface at z = 0,
z pointing up). Boundary conditions:

* base ``z = -h``: bonded, ``u = 0``;
* axis ``r = 0``: ``u_r = 0``;
* outer side ``r = r_out``: ``u_r = 0`` (roller) by default, or traction free
  (``outer="free"``); ``r_out = 10 * max(h, contact size)``;
* top ``z = 0``: zero shear traction everywhere (frictionless), zero normal traction outside the
  contact, prescribed ``u_z`` on the contact.

Indenters (rigid, frictionless, on the axis):

* ``"sphere"`` of radius ``R``: gap to the undeformed surface ``R - sqrt(R^2 - r^2) - d(t)``; the
  contact set is found at every time sample by an active set on the top-surface nodes (nodal
  u_z prescribed on the indenter in contact, tensile nodes released, penetrating nodes added),
  solved as the equivalent bound-constrained quadratic programme by Lawson-Hanson NNLS, which
  is exactly such an active-set method and cannot cycle;
* ``"punch"`` (flat, sharp-edged) of radius ``a``: ``u_z = -d(t)`` for ``r <= a`` while
  ``d > 0`` (the face is held in full contact: during a fast viscoelastic unloading the force
  may turn negative, i.e. adhesive, where a real punch would lift off).

The sphere's contact radius is taken between the last node in contact and the first free one,
by fitting ``gap ~ (r - a)^(3/2)`` to the gaps of the first two free nodes.

Material: relaxation modulus in tension ``E(t) = E_inf + sum_j E_j exp(-t / tau_j)`` [Pa] and a
constant Poisson ratio ``nu``, so that the whole stiffness tensor relaxes in proportion to
``E(t)``: ``sigma(t) = int_0^t E(t - s) C1 : d eps/ds ds`` with ``C1`` the elastic tensor for
unit Young modulus. Mixed displacement-pressure form (Taylor-Hood P2/P1 triangles), exact for
``nu = 0.5`` (the pressure is a Lagrange multiplier of ``div u = 0``).

Time integration: with the strain piecewise linear in time between samples, the internal
strain-like variables ``q_j(t) = int_0^t exp(-(t - s)/tau_j) d eps/ds ds`` obey exactly
``q_j(t + dt) = exp(-dt/tau_j) q_j(t) + tau_j/dt (1 - exp(-dt/tau_j)) (eps(t+dt) - eps(t))``.
Then ``sigma(t + dt) = E_eff C1 : (eps(t + dt) + eta)`` with
``E_eff = E_inf + sum_j E_j tau_j/dt (1 - exp(-dt/tau_j))`` and a known history strain ``eta``
at the quadrature points. Because the stiffness is ``E_eff`` times a fixed matrix (the pressure
is scaled by ``E_eff``), the system is factorised once for the whole history; the contact is
solved in a small dense problem on the candidate surface nodes (surface compliance matrix from
the same factorisation).

Units: SI throughout (m, s, Pa, N).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import solve_triangular
from scipy.optimize import nnls
from skfem import (
    Basis,
    BilinearForm,
    ElementTriP1,
    ElementTriP2,
    ElementVector,
    LinearForm,
    MeshTri,
    asm,
)

__all__ = ["Result", "MESH_LEVELS", "indent", "build_mesh"]

#: named mesh levels: number of element sizes across the characteristic length
#: ``min(contact size, h)`` in the refined zone under the contact
MESH_LEVELS = {"coarse": 10.0, "default": 20.0, "fine": 50.0}
#: growth of the element size with distance from the refined zone (size = hmin + G * distance)
GRADING = 0.3
#: outer radius of the model in units of max(thickness, candidate-contact radius): the sphere
#: candidates reach min(2.5 sqrt(R d_max), 0.9 R), the punch a
OUTER_FACTOR = 10.0


@dataclass(frozen=True)
class Result:
    """Output of :func:`indent`.

    Attributes
    ----------
    t : time samples [s] (a copy of the input)
    force : total reaction on the indenter [N] per sample, positive pushing into the tissue
    contact_radius : contact radius [m] per sample (0 out of contact)
    profiles : per requested time, ``(r [m], u_z [m])`` of the top surface sorted by ``r``, with
        ``u_z`` positive downward (depth below the undeformed surface)
    n_elements : number of triangles in the mesh
    hmin : element size under the contact [m]
    """

    t: np.ndarray
    force: np.ndarray
    contact_radius: np.ndarray
    profiles: list = field(default_factory=list)
    n_elements: int = 0
    hmin: float = 0.0


# --------------------------------------------------------------------------- mesh


def build_mesh(
    thickness: float, r_out: float, zone: float, hmin: float, edge: float | None = None
) -> MeshTri:
    """Graded triangle mesh of the rectangle [0, r_out] x [-thickness, 0] [m].

    The element size is about ``hmin`` [m] on the surface segment ``0 <= r <= zone`` [m] and grows
    as ``hmin + GRADING * distance`` away from it; if ``edge`` [m] is given, the size also goes
    down to ``hmin / 4`` near the surface point ``(edge, 0)`` (the punch edge singularity).
    Built by red-green-blue refinement of a coarse structured mesh.
    """
    n_z = max(1, int(np.ceil(thickness / min(thickness, r_out) * 2)))
    n_r = max(1, int(np.ceil(r_out / thickness * n_z)))
    mesh = MeshTri.init_tensor(
        np.linspace(0.0, r_out, n_r + 1), np.linspace(-thickness, 0.0, n_z + 1)
    )

    def target(x: np.ndarray) -> np.ndarray:
        rr = np.clip(x[0] - zone, 0.0, None)
        dist = np.sqrt(rr**2 + x[1] ** 2)
        s = hmin + GRADING * dist
        if edge is not None:
            de = np.sqrt((x[0] - edge) ** 2 + x[1] ** 2)
            s = np.minimum(s, 0.25 * hmin + GRADING * de)
        return s

    for _ in range(60):
        p = mesh.p[:, mesh.t]  # (2, 3, nel)
        edges = np.stack(
            [
                np.linalg.norm(p[:, 0] - p[:, 1], axis=0),
                np.linalg.norm(p[:, 1] - p[:, 2], axis=0),
                np.linalg.norm(p[:, 2] - p[:, 0], axis=0),
            ]
        )
        diam = edges.max(axis=0)
        # size demanded at the point of the element closest to the refined zone (its vertices)
        s = np.min(np.stack([target(p[:, k]) for k in range(3)]), axis=0)
        marked = np.nonzero(diam > 1.5 * s)[0]
        if marked.size == 0:
            break
        mesh = mesh.refined(marked)
    else:  # pragma: no cover - guard
        raise RuntimeError("mesh refinement did not converge")
    return mesh


# --------------------------------------------------------------------------- forms


def _strain(u, x):
    """Axisymmetric small strain (rr, zz, tt, rz) of a vector field u = (u_r, u_z)."""
    val = np.asarray(u)
    return (u.grad[0][0], u.grad[1][1], val[0] / x[0], 0.5 * (u.grad[0][1] + u.grad[1][0]))


def _ddot_dev(a, b):
    """dev(a) : dev(b) for axisymmetric symmetric tensors given as (rr, zz, tt, rz)."""
    full = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + 2.0 * a[3] * b[3]
    return full - (a[0] + a[1] + a[2]) * (b[0] + b[1] + b[2]) / 3.0


def _make_forms(g1: float, k1_inv: float, stiffer=None):
    """The forms for unit Young modulus; ``stiffer(x)``: the modulus' factor at the points
    ``x`` (an inclusion; None: 1 everywhere), on the shear terms (incompressible only)."""

    def factor(x):
        return 1.0 if stiffer is None else stiffer(x)

    @BilinearForm
    def a_uu(u, v, w):
        shear = 2.0 * g1 * factor(w.x)
        return shear * _ddot_dev(_strain(u, w.x), _strain(v, w.x)) * 2.0 * np.pi * w.x[0]

    @BilinearForm
    def b_pu(u, q, w):  # rows: pressure test q, columns: displacement trial u
        e = _strain(u, w.x)
        return -(e[0] + e[1] + e[2]) * q * 2.0 * np.pi * w.x[0]

    @BilinearForm
    def m_pp(p, q, w):
        return -k1_inv * p * q * 2.0 * np.pi * w.x[0]

    @LinearForm
    def hist_u(v, w):
        eta = (w["err"], w["ezz"], w["ett"], w["erz"])
        shear = 2.0 * g1 * factor(w.x)
        return -shear * _ddot_dev(eta, _strain(v, w.x)) * 2.0 * np.pi * w.x[0]

    @LinearForm
    def hist_p(q, w):
        return (w["err"] + w["ezz"] + w["ett"]) * q * 2.0 * np.pi * w.x[0]

    return a_uu, b_pu, m_pp, hist_u, hist_p


# --------------------------------------------------------------------------- input checks


def _check_inputs(indenter, size, t, depth, thickness, E_inf, prony, nu, profile_at):
    if indenter not in ("sphere", "punch"):
        raise ValueError(f"indenter must be 'sphere' or 'punch', got {indenter!r}")
    if not (np.isfinite(size) and size > 0):
        raise ValueError(f"size (indenter radius [m]) must be positive, got {size!r}")
    if not (np.isfinite(thickness) and thickness > 0):
        raise ValueError(f"thickness [m] must be positive, got {thickness!r}")
    if not (np.isfinite(E_inf) and E_inf > 0):
        raise ValueError(f"E_inf [Pa] must be positive, got {E_inf!r}")
    if not (np.isfinite(nu) and -1.0 < nu <= 0.5):
        raise ValueError(f"nu must be in (-1, 0.5], got {nu!r}")
    t = np.asarray(t, dtype=float)
    depth = np.asarray(depth, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("t [s] must be a 1-D array of at least two samples")
    if depth.shape != t.shape:
        raise ValueError(f"depth has shape {depth.shape}, t has shape {t.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(depth))):
        raise ValueError("t and depth must be finite")
    if t[0] != 0.0:
        raise ValueError(f"t must start at 0 s, got t[0] = {t[0]}")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    if depth[0] != 0.0:
        raise ValueError(f"depth[0] must be 0 m, got {depth[0]}")
    if np.any(depth < 0):
        raise ValueError("depth [m] must be >= 0")
    if depth.max() <= 0:
        raise ValueError("depth is zero everywhere: nothing to indent")
    if indenter == "sphere" and depth.max() >= 0.5 * size:
        raise ValueError("sphere depth must stay below R/2 (small-strain contact)")
    terms = []
    for item in prony:
        try:
            e_j, tau_j = (float(v) for v in item)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"prony terms must be (E_j [Pa], tau_j [s]) pairs, got {item!r}"
            ) from exc
        if not (np.isfinite(e_j) and e_j >= 0 and np.isfinite(tau_j) and tau_j > 0):
            raise ValueError(f"prony term needs E_j >= 0 and tau_j > 0, got {item!r}")
        terms.append((e_j, tau_j))
    prof = np.asarray(list(profile_at), dtype=float)
    if prof.size and (np.any(prof < t[0]) or np.any(prof > t[-1])):
        raise ValueError("profile_at times must lie within [t[0], t[-1]]")
    return t, depth, terms, prof


# --------------------------------------------------------------------------- solver


def indent(
    indenter: str,
    size: float,
    t: np.ndarray,
    depth: np.ndarray,
    thickness: float,
    E_inf: float,
    prony: Sequence[tuple[float, float]] = (),
    nu: float = 0.5,
    mesh: str | float = "default",
    profile_at: Sequence[float] = (),
    outer: str = "roller",
    inclusion: tuple[float, float, float, float] | None = None,
) -> Result:
    """Indent a bonded linear viscoelastic layer with a rigid frictionless axisymmetric indenter.

    Parameters
    ----------
    indenter : ``"sphere"`` or ``"punch"`` (flat, sharp-edged)
    size : sphere radius R [m] or punch radius a [m]
    t : time samples [s], strictly increasing, ``t[0] = 0``
    depth : indentation depth d(t) [m] >= 0 at the samples, ``depth[0] = 0``; taken piecewise
        linear in time between samples (loading, hold and unloading allowed)
    thickness : layer thickness h [m] (bonded to a rigid base at z = -h)
    E_inf : long-time (equilibrium) Young modulus [Pa]
    prony : Prony terms ``(E_j [Pa], tau_j [s])`` of ``E(t) = E_inf + sum E_j exp(-t/tau_j)``
    nu : constant Poisson ratio [-], in (-1, 0.5]; 0.5 is exactly incompressible
    mesh : ``"coarse"``, ``"default"``, ``"fine"`` or an element size under the contact [m]
    profile_at : times [s] (within ``t``) at which to return the top-surface profile; the profile
        is interpolated linearly between the neighbouring samples
    outer : outer side condition, ``"roller"`` (u_r = 0) or ``"free"`` (traction free)
    inclusion : ``(radius [m], top [m], bottom [m], ratio)``: a disc on the axis from ``top``
        to ``bottom`` below the surface whose modulus is ``ratio`` times the layer's (the same
        relaxation function); ``nu = 0.5`` only

    Returns
    -------
    Result with force [N] (positive pushing into the tissue), contact radius [m] and profiles.
    """
    t, depth, terms, prof_t = _check_inputs(
        indenter, size, t, depth, thickness, E_inf, prony, nu, profile_at
    )
    if outer not in ("roller", "free"):
        raise ValueError(f"outer must be 'roller' or 'free', got {outer!r}")
    stiffer = None
    if inclusion is not None:
        radius, top, bottom, ratio = (float(v) for v in inclusion)
        if not (nu == 0.5 and radius > 0 and 0 <= top < bottom <= thickness and ratio > 0):
            raise ValueError(f"inclusion (radius, top, bottom, ratio) invalid: {inclusion!r}")

        def stiffer(x, radius=radius, top=top, bottom=bottom, ratio=ratio):  # (bound now)
            inside = (x[0] < radius) & (x[1] <= -top) & (x[1] >= -bottom)
            return np.where(inside, ratio, 1.0)

    d_max = float(depth.max())

    # ---- geometry and mesh
    if indenter == "sphere":
        a_est = np.sqrt(size * d_max)  # Hertz contact radius at the deepest point
        zone = 1.5 * a_est  # thin incompressible layers: contact up to ~1.4 a_est at chi = 1
        r_cand = min(2.5 * a_est, 0.9 * size)
        edge = None
        lchar = min(a_est, thickness)
    else:
        a_est = size
        zone = size
        r_cand = size
        edge = size
        lchar = min(size, thickness)
    if isinstance(mesh, str):
        if mesh not in MESH_LEVELS:
            raise ValueError(
                f"mesh must be one of {sorted(MESH_LEVELS)} or a size [m], got {mesh!r}"
            )
        hmin = lchar / MESH_LEVELS[mesh]
    else:
        hmin = float(mesh)
        if not (np.isfinite(hmin) and 0 < hmin <= lchar):
            raise ValueError(f"mesh size [m] must be in (0, {lchar:g}], got {mesh!r}")
    r_out = OUTER_FACTOR * max(thickness, r_cand)
    m = build_mesh(thickness, r_out, zone, hmin, edge)

    # ---- bases and matrices (unit Young modulus; pressure scaled by E_eff)
    ub = Basis(m, ElementVector(ElementTriP2()), intorder=4)
    pb = Basis(m, ElementTriP1(), intorder=4)
    g1 = 1.0 / (2.0 * (1.0 + nu))
    k1_inv = 0.0 if nu == 0.5 else 3.0 * (1.0 - 2.0 * nu)
    a_uu, b_pu, m_pp, hist_u, hist_p = _make_forms(g1, k1_inv, stiffer)
    A = asm(a_uu, ub)
    B = asm(b_pu, ub, pb)
    assert B.shape == (pb.N, ub.N)
    M = asm(m_pp, pb) if k1_inv > 0 else sp.csr_matrix((pb.N, pb.N))
    K = sp.bmat([[A, B.T], [B, M]], format="csc")
    nu_dofs, n_tot = ub.N, ub.N + pb.N

    ir, iz = ub.split_indices()
    loc = ub.doflocs
    tol = 1e-9 * max(thickness, r_out)
    fixed = [iz[np.abs(loc[1, iz] + thickness) < tol], ir[np.abs(loc[1, ir] + thickness) < tol]]
    fixed.append(ir[np.abs(loc[0, ir]) < tol])
    if outer == "roller":
        fixed.append(ir[np.abs(loc[0, ir] - r_out) < tol])
    fixed = np.unique(np.concatenate(fixed))
    free = np.setdiff1d(np.arange(n_tot), fixed)
    lu = spla.splu(K[free][:, free].tocsc())

    def solve(rhs: np.ndarray) -> np.ndarray:
        x = np.zeros((n_tot,) + rhs.shape[1:])
        x[free] = lu.solve(np.ascontiguousarray(rhs[free]))
        return x

    top = iz[np.abs(loc[1, iz]) < tol]
    top = top[np.argsort(loc[0, top])]
    r_top = loc[0, top]
    cand = top[r_top <= r_cand * (1 + 1e-9)]
    r_c = loc[0, cand]
    nc = cand.size
    # surface compliance of the candidates (unit modulus): u = G f, w_cand = C f
    rhs = np.zeros((n_tot, nc))
    rhs[cand, np.arange(nc)] = 1.0
    G = solve(rhs)
    C = G[cand]
    C = 0.5 * (C + C.T)
    chol = np.linalg.cholesky(C)

    # ---- viscoelastic bookkeeping
    e_j = np.array([e for e, _ in terms])
    tau_j = np.array([tau for _, tau in terms])
    nel, nqp = m.t.shape[1], ub.X.shape[1]
    q = np.zeros((len(terms), 4, nel, nqp))  # internal strains q_j
    eps_prev = np.zeros((4, nel, nqp))
    has_hist = len(terms) > 0 and np.any(e_j > 0)

    def strain_at_qp(x: np.ndarray) -> np.ndarray:
        f = ub.interpolate(x[:nu_dofs])
        xq = np.asarray(ub.global_coordinates())
        return np.stack(_strain(f, xq))

    n = t.size
    force = np.zeros(n)
    crad = np.zeros(n)
    wz_hist = np.zeros((n, top.size))
    x = np.zeros(n_tot)

    for k in range(1, n):
        dt = t[k] - t[k - 1]
        d = depth[k]
        if has_hist:
            ex = np.exp(-dt / tau_j)
            gam = tau_j / dt * -np.expm1(-dt / tau_j)
            e_eff = E_inf + float(np.sum(e_j * gam))
            # eta = sum_j E_j (exp_j q_j - gamma_j eps_prev) / E_eff
            eta = (
                np.tensordot(e_j * ex, q, axes=(0, 0)) - float(np.sum(e_j * gam)) * eps_prev
            ) / e_eff
            fields = {"err": eta[0], "ezz": eta[1], "ett": eta[2], "erz": eta[3]}
            f_h = np.concatenate([asm(hist_u, ub, **fields), asm(hist_p, pb, **fields)])
            x_free = solve(f_h)
        else:
            e_eff = E_inf
            x_free = np.zeros(n_tot)
        w_free = x_free[cand]

        # ---- contact: target u_z on the candidates
        if d <= 0:
            active = np.zeros(nc, dtype=bool)
            lam = np.zeros(nc)
        elif indenter == "punch":
            active = np.ones(nc, dtype=bool)
            lam = np.linalg.solve(C, -d - w_free)
        else:
            target = -d + size - np.sqrt(size**2 - r_c**2)
            # nodal contact forces f = -y <= 0 (compressive, z up), the surface stays below the
            # indenter: gap = target - w = target - w_free + C y >= 0, and y * gap = 0;
            # min 1/2 y.C.y + y.(target - w_free), y >= 0, i.e. NNLS on the Cholesky factor
            # (Lawson-Hanson: an active set that adds the most penetrating node and releases
            # nodes whose reaction turns tensile, finite and cycle free)
            rhs_c = solve_triangular(chol, w_free - target, lower=True)
            y, _ = nnls(chol.T, rhs_c, maxiter=50 * nc)
            lam = -y
            active = y > 0
            if active.any() and np.nonzero(active)[0].max() == nc - 1:
                raise RuntimeError("contact reached the last candidate node: enlarge r_cand")
        x = x_free + G @ lam
        force[k] = -e_eff * float(lam.sum())

        # ---- contact radius
        if d > 0 and active.any():
            if indenter == "punch":
                crad[k] = size
            else:
                ia = np.nonzero(active)[0].max()
                r0 = r_c[ia]
                w = x[cand]
                gap = target - w
                r1, r2 = r_c[ia + 1], r_c[min(ia + 2, nc - 1)]
                g1_, g2_ = gap[ia + 1], gap[min(ia + 2, nc - 1)]
                a_k = 0.5 * (r0 + r1)
                if g1_ > 0 and g2_ > g1_ and r2 > r1:
                    rho = (g1_ / g2_) ** (2.0 / 3.0)  # gap ~ (r - a)^(3/2) near the edge
                    a_k = (r1 - rho * r2) / (1.0 - rho)
                crad[k] = float(np.clip(a_k, r0, r1))
        wz_hist[k] = x[top]

        # ---- history update
        if has_hist:
            eps = strain_at_qp(x)
            q = ex[:, None, None, None] * q + gam[:, None, None, None] * (eps - eps_prev)[None]
            eps_prev = eps

    profiles = []
    for tp in prof_t:
        j = int(np.searchsorted(t, tp))
        if j == 0:
            uz = wz_hist[0]
        else:
            s = (tp - t[j - 1]) / (t[j] - t[j - 1])
            uz = (1 - s) * wz_hist[j - 1] + s * wz_hist[j]
        profiles.append((r_top.copy(), -uz.copy()))
    return Result(
        t=t.copy(),
        force=force,
        contact_radius=crad,
        profiles=profiles,
        n_elements=int(nel),
        hmin=float(hmin),
    )
