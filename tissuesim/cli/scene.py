"""``tissuesim scene --export``: the composed palpation scene as MJCF, for MuJoCo's viewer."""

from tissuesim import arm as arms
from tissuesim.indenters import KINDS, Indenter
from tissuesim.tissue import CONTACT_MODES, DEFAULT_CONTACT, PATCH_SIDE
from tissuesim.units import parse_quantity


def add_parser(sub) -> None:
    s = sub.add_parser(
        "scene",
        help="compose a palpation scene and export its MJCF",
        description="Write the composed MJCF (with assets) for MuJoCo's viewer: the arm, the "
        "indenter and the tissue patch, with its surface grid when --grid is given (the "
        "quasi-static tissue as a visual height field, the MuJoCo-contact tissue as node "
        "bodies).",
    )
    s.add_argument(
        "--export",
        required=True,
        metavar="FILE.xml",
        help="MJCF file to write (required; a character device or FIFO is written in place)",
    )
    s.add_argument("--arm", default="psm", choices=arms.CHOICES, help="arm (default psm)")
    s.add_argument("--indenter", default="flat", choices=KINDS, help="indenter (default flat)")
    s.add_argument(
        "--indenter-size",
        help="flat: face side (default 30mm); wedge: edge length (30mm); sphere: radius (5mm)",
    )
    patch = f"{PATCH_SIDE * 1e3:g}mm"
    s.add_argument("--patch", default=patch, help=f"side of the square patch (default {patch})")
    s.add_argument(
        "--grid", type=int, help="surface nodes per side, 2..256 (default: no grid, a plain block)"
    )
    s.add_argument(
        "--contact",
        default=DEFAULT_CONTACT,
        choices=list(CONTACT_MODES),
        help=f"tissue contact mode of the grid (default {DEFAULT_CONTACT})",
    )
    s.set_defaults(run=run)


def run(args) -> int:
    from tissuesim import scene
    from tissuesim.errors import ParameterError
    from tissuesim.outputs import check_output
    from tissuesim.tissue import GridSpec

    dest = check_output(args.export, (".xml",))
    ind = Indenter.default(args.indenter)
    if args.indenter_size:
        ind = Indenter(
            args.indenter, parse_quantity(args.indenter_size, "length", "--indenter-size")
        )
    side = parse_quantity(args.patch, "length", "--patch")
    grid = None
    if args.grid is not None:
        if not 2 <= args.grid <= 256:
            raise ParameterError("grid", f"must be 2..256 nodes a side, got {args.grid}")
        grid = GridSpec(args.grid, args.grid, side / args.grid)
    spec = scene.SceneSpec(
        arm=args.arm, indenter=ind, patch_size=(side, side), grid=grid, contact=args.contact
    )
    scene.build(spec).export(dest)  # refuses what MuJoCo cannot load
    what = f"{args.grid} x {args.grid} grid, {args.contact} contact" if grid else "no grid"
    print(
        f"scene ({args.arm}, {args.indenter} indenter, {side * 1e3:g} mm patch, {what}) "
        f"-> {args.export}"
    )
    return 0
