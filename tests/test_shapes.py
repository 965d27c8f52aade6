"""The indenter's analytic shapes against a second code path.

The exact pressed interval of a line (``shapes._pressed_interval``, used by the sub-cell
coverage of the outline's cells) against bisection of the point depth
(``shapes._depth_at``) for tilted boxes, spheres, a box with its stem, and a box with a
sphere beside it listed first (its interval joins the box's only on a second pass)."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tissuesim.tissue import shapes

XML = """<mujoco><worldbody><body name="b">
  <geom name="box" type="box" size="0.003 0.002 0.0015"/>
  <geom name="ball" type="sphere" size="0.0025"/>
  <geom name="stem" type="cylinder" size="0.001 0.004"/>
  <geom name="side" type="sphere" size="0.002"/>
</body></worldbody></mujoco>"""


def _bisected_end(args, px, py, dx, dy, outer):
    """The pressed interval's end from t = 0 towards ``outer`` [m] by bisection (60)."""
    inner = 0.0
    if shapes._depth_at(*args, px + outer * dx, py + outer * dy) > 0:
        return outer
    for _ in range(60):
        mid = 0.5 * (inner + outer)
        if shapes._depth_at(*args, px + mid * dx, py + mid * dy) > 0:
            inner = mid
        else:
            outer = mid
    return 0.5 * (inner + outer)


OFFSET = {"stem": (0.0, 0.0, 0.0035), "side": (0.003, 0.0, 0.0)}  # [m] in the body's frame


@pytest.mark.parametrize("geoms", [("box",), ("ball",), ("box", "stem"), ("side", "box")])
def test_the_pressed_interval_of_a_line_equals_bisection(geoms):
    model = mujoco.MjModel.from_xml_string(XML)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        R = Rotation.from_rotvec(rng.normal(0.0, 0.3, 3)).as_matrix()
        centre = np.array([0.0, 0.0, rng.uniform(-0.002, 0.002)])
        ids = tuple(model.geom(name).id for name in geoms)
        pos = [centre + R @ np.array(OFFSET.get(name, (0.0, 0.0, 0.0))) for name in geoms]
        found = shapes.Geoms(tuple(shapes.shape_of(model, g) for g in ids), ids)
        args = found.place(pos, [R.ravel()] * len(ids))
        px, py = rng.uniform(-0.003, 0.003, 2)
        if not shapes._depth_at(*args, px, py) > 0:
            continue  # the interval runs through a pressed point
        for dx, dy in ((1.0, 0.0), (0.0, 1.0)):
            lo, hi = shapes._pressed_interval(*args, px, py, dx, dy)
            assert lo <= 0.0 <= hi
            reach = 0.01
            assert min(hi, reach) == pytest.approx(
                _bisected_end(args, px, py, dx, dy, reach), abs=1e-12
            )
            assert max(lo, -reach) == pytest.approx(
                _bisected_end(args, px, py, dx, dy, -reach), abs=1e-12
            )
            checked += 1
    assert checked > 100  # lines through a pressed point: achieved 232, 198, 232, 236
