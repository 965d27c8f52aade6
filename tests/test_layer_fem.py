"""The layer coupling against the independent finite-element reference (tests/fem_layer.py).

A linear viscoelastic tissue (beef-liver-A, a Wiechert element, Table 4.3 per m^2: its
uniaxial relaxation modulus is ``E(t) = H (k0 + sum k_j exp(-t k_j / b_j))``) on a 10 mm
layer bonded to a rigid base, incompressible, at three rates (ramps of 0.05, 0.5 and
5 s, the branches' time constants being 0.33 and 15 s), then held:

- a 5 mm sphere pressed 1.5 mm (``chi = sqrt(R d) / h = 0.27``), through the whole
  MuJoCo scene (kinematic indenter): force at every sample and the surface profile
  around the contact at the end of the ramp;
- a circular flat punch of radius 3 mm pressed 0.5 mm, by the layer operator and the
  correspondence principle (the tissue's flat-punch force is its elastic stiffness
  times the uniaxial stress history, test_layer_tissue.py shows the scene gives it to
  1e-10; the simulator's punch is square, the reference's round).

The reference shares no code with tissuesim: axisymmetric Taylor-Hood elements with
its own viscoelastic time stepping and contact active set. The issue asks for 3 % of
peak and 0.1 mm.
"""

import math

import numpy as np
import pytest

from tissuesim import library, protocols, scene
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.simulate import simulate
from tissuesim.tissue import GridSpec
from tissuesim.tissue.layer import Layer

fem_layer = pytest.importorskip("fem_layer", reason="tests/fem_layer.py needs scikit-fem")

H = 0.02  # [m] height of the specimens the law was measured on
LAYER = 0.01  # [m]
LINEAR = library.get("beef-liver-A").specific_params()
RAMPS = (0.05, 0.5, 5.0)  # [s]


def prony(p=LINEAR):
    """``E_inf`` and the Prony terms [Pa, s] of the Wiechert element's uniaxial law."""
    return H * p.k0, [(H * p.k1, p.b1 / p.k1), (H * p.k2, p.b2 / p.k2)]


def _sphere(ramp, n, side, mesh):
    R, d = 5e-3, 1.5e-3
    history = protocols.ramp_hold(d, d / ramp, 0.3 * ramp, 1e-3)
    grid = GridSpec(n, n, side / n, thickness=LAYER, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", R), grid=grid)
    rec = palpate(Palpation(spec, LINEAR, history, frames_every=10))
    t = np.linspace(0.0, rec.t[-1], 61)
    depth = np.interp(t, rec.t, np.maximum(rec["depth_m"], 0.0))
    e_inf, terms = prony()
    ref = fem_layer.indent(
        "sphere", R, t, depth, LAYER, e_inf, terms, nu=0.5, mesh=mesh, profile_at=[ramp]
    )
    force = np.interp(t, rec.t, rec["force_N"])
    frame = int(np.argmin(np.abs(rec.frames_t - ramp)))
    r_nodes = np.hypot(*grid.node_xy().T)
    r_fem, u_fem = ref.profiles[0]
    near = r_nodes < 3 * math.sqrt(R * d)  # the contact and the dent around it
    profile = np.abs(rec.frames[frame][near] - np.interp(r_nodes[near], r_fem, u_fem)).max()
    return {
        "force_error_of_peak": float(np.abs(force - ref.force).max() / ref.force.max()),
        "peak_N": float(ref.force.max()),
        "profile_error_m": float(profile),
    }


def _punch(ramp, n, side, mesh):
    a, d = 3e-3, 0.5e-3
    t = np.linspace(0.0, 1.3 * ramp, 66)
    depth = np.minimum(t / ramp, 1.0) * d
    layer = Layer(n, n, side / n, LAYER, 0.5, H)
    X, Y = GridSpec(n, n, side / n).node_xy().T
    x, lower = np.zeros(n * n), np.zeros(n * n)
    on = X * X + Y * Y < a * a

    def commit(x, active):
        return None

    layer.contact(np.where(on, 1.0, -np.inf), x, on, lower, lambda m: None, commit)
    stiffness = float(x.sum()) / H * layer.cell**2  # elastic force per unit E and depth [m]
    t_fine = np.linspace(0, t[-1], 2001)
    fine = protocols.from_samples(t_fine, np.interp(t_fine, t, depth))
    sigma = np.interp(t, fine.t, simulate(LINEAR, fine).force)  # uniaxial stress [Pa]
    force = stiffness * H * sigma
    e_inf, terms = prony()
    ref = fem_layer.indent("punch", a, t, depth, LAYER, e_inf, terms, nu=0.5, mesh=mesh)
    return {
        "force_error_of_peak": float(np.abs(force - ref.force).max() / ref.force.max()),
        "peak_N": float(ref.force.max()),
    }


def _sphere_unload(n, side, mesh):
    """Pressed 1.5 mm in 0.5 s and drawn back out in 0.5 s: the contact shrinks, the nodes
    it leaves are released at their free depth (the viscoelastic surface lags the ball)."""
    R, d = 5e-3, 1.5e-3
    t_knots, x_knots = [0.0, 0.5, 1.0, 1.2], [0.0, d, 0.0, 0.0]
    t_fine = np.arange(0.0, 1.2 + 5e-4, 1e-3)
    history = protocols.from_samples(t_fine, np.interp(t_fine, t_knots, x_knots))
    grid = GridSpec(n, n, side / n, thickness=LAYER, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", R), grid=grid)
    rec = palpate(Palpation(spec, LINEAR, history))
    t = np.linspace(0.0, rec.t[-1], 121)
    depth = np.interp(t, rec.t, np.maximum(rec["depth_m"], 0.0))
    e_inf, terms = prony()
    ref = fem_layer.indent("sphere", R, t, depth, LAYER, e_inf, terms, nu=0.5, mesh=mesh)
    force = np.interp(t, rec.t, rec["force_N"])
    return {
        "force_error_of_peak": float(np.abs(force - ref.force).max() / ref.force.max()),
        "lost_contact_s": float(t[np.argmax((t > 0.5) & (ref.force <= 0))]),
        "min_force_N": float(force.min()),
    }


INCLUSION = (3e-3, 1e-3, 4e-3, 5.0)  # [m, m, m, -]: radius, top, bottom, modulus ratio


def _sphere_over_an_inclusion(n, side, mesh):
    """A disc 5x stiffer, 3 mm in radius, from 1 to 4 mm deep, right under the sphere:
    tissuesim's map gives its nodes the inclusion in series under healthy tissue (their
    own law) while the layer's operator stays the base tissue's; the reference resolves
    the disc in the layer. The error is that approximation's, reported."""
    import tempfile
    from pathlib import Path

    from tissuesim.tissue import map_file

    radius, top, bottom, ratio = INCLUSION
    text = f"""base = "beef-liver-A"
[[region]]
name = "inclusion"
shape = "disc"
center = ["0mm", "0mm"]
radius = "{radius * 1e3}mm"
stiffness_scale = {ratio}
depth = "{top * 1e3}mm"
thickness = "{(bottom - top) * 1e3}mm"
"""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "inclusion.toml"
        path.write_text(text)
        tissue_map = map_file.load(str(path), lambda name: library.get(name).specific_params())
    R, d, ramp = 5e-3, 1.5e-3, 0.5
    history = protocols.ramp_hold(d, d / ramp, 0.3 * ramp, 1e-3)
    grid = GridSpec(n, n, side / n, thickness=LAYER, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", R), grid=grid)
    rec = palpate(Palpation(spec, tissue_map.network(grid), history))
    t = np.linspace(0.0, rec.t[-1], 61)
    depth = np.interp(t, rec.t, np.maximum(rec["depth_m"], 0.0))
    e_inf, terms = prony()
    ref = fem_layer.indent(
        "sphere", R, t, depth, LAYER, e_inf, terms, nu=0.5, mesh=mesh, inclusion=INCLUSION
    )
    plain = fem_layer.indent("sphere", R, t, depth, LAYER, e_inf, terms, nu=0.5, mesh=mesh)
    force = np.interp(t, rec.t, rec["force_N"])
    return {
        "force_error_of_peak": float(np.abs(force - ref.force).max() / ref.force.max()),
        "reference_stiffening": float(ref.force.max() / plain.force.max()),
        "tissuesim_stiffening_over_reference_plain": float(force.max() / plain.force.max()),
    }


def compare_with_fem(fine: bool = False) -> dict:
    """Both indenters at the three rates: errors against the reference (the benchmark
    runs it with ``fine=True``: a 48 x 48 grid and the reference's fine mesh)."""
    n, mesh = (48, "fine") if fine else (32, "default")
    # the punch's sharp edge is a staircase of cells: 3.1 % at 32 nodes, 1.8 % at 64, 0.5 %
    # at 96; it runs on the operator alone, so a fine grid costs little
    return {
        "grid": n,
        "punch_grid": 3 * n,
        "patch_m": 0.016,
        "layer_m": LAYER,
        "mesh": mesh,
        "sphere": {f"ramp_{r:g}s": _sphere(r, n, 0.016, mesh) for r in RAMPS},
        "punch": {f"ramp_{r:g}s": _punch(r, 3 * n, 0.016, mesh) for r in RAMPS},
        "sphere_unload": _sphere_unload(n, 0.016, mesh),
        "sphere_over_an_inclusion": _sphere_over_an_inclusion(n, 0.016, mesh),
    }


@pytest.fixture(scope="module")
def comparison():
    return compare_with_fem()


@pytest.mark.parametrize("ramp", RAMPS)
def test_a_sphere_on_the_layer_follows_the_finite_element_reference(comparison, ramp):
    row = comparison["sphere"][f"ramp_{ramp:g}s"]
    assert row["force_error_of_peak"] < 0.01  # achieved 0.33 %, 0.35 %, 0.42 %
    assert row["profile_error_m"] < 0.05e-3  # achieved 0.010 mm (the issue asks 0.1 mm)


@pytest.mark.parametrize("ramp", RAMPS)
def test_a_round_punch_on_the_layer_follows_the_finite_element_reference(comparison, ramp):
    error = comparison["punch"][f"ramp_{ramp:g}s"]["force_error_of_peak"]
    assert error < 0.015  # achieved 0.51 % at every rate


def test_a_sphere_drawn_back_out_of_the_layer_follows_the_finite_element_reference(comparison):
    """Unloading: the contact shrinks faster than the ball retreats (the surface lags);
    released nodes go to their free depth; the force never pulls."""
    row = comparison["sphere_unload"]
    assert row["force_error_of_peak"] < 0.01  # achieved 0.35 %
    assert row["min_force_N"] >= -1e-12  # achieved -1.5e-15 (rounding), never pulling


def test_a_sphere_over_a_stiff_inclusion_is_reported_against_the_reference(comparison):
    """Heterogeneous tissue on the layer is an approximation (docs/layer.md): the
    inclusion's stiffening is felt, within a bound that states the achieved error."""
    row = comparison["sphere_over_an_inclusion"]
    assert row["reference_stiffening"] > 1.2  # the disc matters: achieved 1.60
    # tissuesim feels 1.32 of it: the operator spreads the load as the base tissue does
    assert row["force_error_of_peak"] < 0.25  # achieved 17.7 % of peak
