"""The object library in real MuJoCo: every category compiles, rests, and has the sites and joints it claims.

Each scene is a floor, a kitchen table at the origin (top at z = 0.80) and the part
under test on the table (or, for tables, beside it), stepped with the simulator's
settings (2 ms, implicitfast, elliptic cones, noslip). Containers and drawers are
checked the way predicates use them: an object put in must end with its origin inside
the region box. Grasp hints and handles are checked with a stand-in Panda hand (its
collision boxes, 70 N): every object lifts from its hint, every drawer opens from a
front grasp, the knob turns when its lever is pushed and the door opens along its arc.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from roboreel.control.world import catalog, geometry
from roboreel.control.world.parts import Part

TABLE_TOP = 0.80
ON_TABLE = (0.05, 0.0, TABLE_TOP)
#: Fixtures stand on the table facing the robot (at -x): yaw pi puts their front (+x) toward it.
FIXTURE_YAW = math.pi
#: Where extra objects wait, out of the way (and apart), until a test moves them.
ASIDE = ((-0.3, 0.45, TABLE_TOP), (-0.3, -0.45, TABLE_TOP))

OBJECTS = sorted(catalog.OBJECTS)
FIXTURES = sorted(catalog.FIXTURES)

#: Region names LIBERO's BDDL files use on the parts that define them.
LIBERO_REGIONS = {
    "flat_stove": ("cook_region",),
    "wooden_cabinet": ("top_region", "middle_region", "bottom_region", "top_side"),
    "white_cabinet": ("top_region", "middle_region", "bottom_region", "top_side"),
    "wooden_two_layer_shelf": ("top_region", "bottom_region", "top_side"),
    "microwave": ("heating_region", "top_side"),
    "wine_rack": ("top_region",),
    "basket": ("contain_region",),
    "wooden_tray": ("contain_region",),
    "bowl_drainer": ("left_region", "right_region"),
    "desk_caddy": ("front_contain_region", "back_contain_region", "left_contain_region", "right_contain_region"),
}


def _spec() -> mujoco.MjSpec:
    """The simulator's physics settings (``world.scene``), a floor and a kitchen table at the origin."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 3
    catalog.builder_for("floor")(spec, "floor", (0.0, 0.0, 0.0), 0.0)
    catalog.builder_for("kitchen_table")(spec, "kitchen_table", (0.0, 0.0, 0.0), 0.0)
    return spec


def _place(category: str) -> tuple[tuple[float, float, float], float]:
    """Where the part under test goes: tables beside the kitchen table, everything else on it."""
    if category == "floor":
        return (0.0, 0.0, 0.0), 0.0
    if category.endswith("table"):
        return (0.0, 1.5, 0.0), 0.0
    return (ON_TABLE, FIXTURE_YAW) if catalog.is_fixture(category) else (ON_TABLE, 0.3)


def _build(
    category: str, *extra: str, hand: bool = False, yaw: float | None = None
) -> tuple[mujoco.MjModel, mujoco.MjData, Part, list[Part]]:
    """Compile a scene with ``category`` (named ``<category>_1``), ``extra`` objects set aside and maybe a hand."""
    spec = _spec()
    pos, default_yaw = _place(category)
    part = catalog.builder_for(category)(spec, f"{category}_1", pos, default_yaw if yaw is None else yaw)
    others = [catalog.builder_for(cat)(spec, f"{cat}_{i + 2}", ASIDE[i], 0.0) for i, cat in enumerate(extra)]
    if hand:
        _add_hand(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, part, others


def _step(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = 1.0) -> None:
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def _inside(model: mujoco.MjModel, data: mujoco.MjData, site: str, point: np.ndarray) -> bool:
    """Whether a world point lies in a box site (site frame, half sizes)."""
    s = model.site(site).id
    local = data.site_xmat[s].reshape(3, 3).T @ (point - data.site_xpos[s])
    return bool(np.all(np.abs(local) <= model.site_size[s]))


def _site_point(model: mujoco.MjModel, data: mujoco.MjData, site: str, local: tuple[float, float, float]) -> np.ndarray:
    """A point given in a site's frame, as fractions of its half sizes, in world coordinates."""
    s = model.site(site).id
    return data.site_xpos[s] + data.site_xmat[s].reshape(3, 3) @ (np.asarray(local) * model.site_size[s])


def _bottom(model: mujoco.MjModel, data: mujoco.MjData, part: Part) -> np.ndarray:
    """World position of a part's origin (its bottom centre): the point predicates test against regions."""
    return data.xpos[model.body(part.body).id]


def _set_free(model: mujoco.MjModel, data: mujoco.MjData, part: Part, pos: np.ndarray) -> None:
    """Teleport a movable part, upright and at rest, so its bottom centre is at ``pos``."""
    joint = model.joint(f"{part.name}_joint")
    data.qpos[joint.qposadr[0] : joint.qposadr[0] + 7] = [*pos, 1.0, 0.0, 0.0, 0.0]
    data.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = 0.0
    mujoco.mj_forward(model, data)


def _set_joint(model: mujoco.MjModel, data: mujoco.MjData, joint: str, value: float) -> None:
    data.qpos[model.joint(joint).qposadr[0]] = value
    mujoco.mj_forward(model, data)


def _joint_value(model: mujoco.MjModel, data: mujoco.MjData, joint: str) -> float:
    return float(data.qpos[model.joint(joint).qposadr[0]])


# A stand-in for the Panda hand, to check that grasp hints and handles work with its geometry: a free body welded to
# a mocap target, two fingers made of franka_description's collision boxes (rubber tip, diagonal, screw mount), the
# hand's underside 3.7 cm above the pads' centre (its origin, the TCP), and servos squeezing with up to 70 N.
GRIP_FORCE = 70.0
FINGER_BOXES = (  # (half extents, offset from the pad face outward, height above the pads' centre)
    ((0.00875, 0.0076, 0.00925), 0.0076, 0.0),
    ((0.00875, 0.006, 0.0075), 0.016, 0.0165),
    ((0.011, 0.0075, 0.01), 0.0185, 0.034),
)
#: Hand orientation for a front grasp on a fixture at yaw pi: pointing along world +x, fingers closing along z.
FRONT_GRASP = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _add_hand(spec: mujoco.MjSpec) -> None:
    spec.worldbody.add_body(name="hand_target", pos=[0, 0, 1.5], mocap=True)
    hand = spec.worldbody.add_body(name="hand", pos=[0, 0, 1.5], gravcomp=1.0)
    hand.add_freejoint(name="hand_joint")
    weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="hand_target", name2="hand")
    weld.objtype = mujoco.mjtObj.mjOBJ_BODY
    weld.solref, weld.solimp = [0.004, 1.0], [0.99, 0.999, 0.001, 0.5, 2.0]  # stiff: the arm holds the hand still
    hand.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.032, 0.102, 0.046], pos=[0, 0, 0.083], mass=0.7)
    for side, sign in (("a", 1.0), ("b", -1.0)):
        finger = hand.add_body(name=f"finger_{side}", gravcomp=1.0)
        finger.add_joint(
            name=f"finger_{side}_joint",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, sign, 0],
            range=[0, 0.04],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=5.0,
            armature=0.1,
        )
        for half, out, up in FINGER_BOXES:
            finger.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=list(half),
                pos=[0, sign * out, up],
                mass=0.015,
                condim=4,
                priority=1,  # finger contacts use the fingers' stiff settings, as a robot model should
                solref=[0.005, 1.0],
                solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
            )
        servo = spec.add_actuator(name=f"grip_{side}", target=f"finger_{side}_joint", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        servo.gainprm[0] = 2000.0
        servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        servo.biasprm[1], servo.biasprm[2] = -2000.0, -20.0
        servo.forcerange = [-GRIP_FORCE, GRIP_FORCE]
        servo.forcelimited = True


class _Hand:
    """Drives the stand-in hand: poses of its TCP, and the finger opening (closing past zero squeezes)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        self.target = model.body_mocapid[model.body("hand_target").id]
        self.body = model.body("hand").id
        self.width = 0.08

    def place(self, pos: np.ndarray, quat: np.ndarray, width: float = 0.08) -> None:
        self.data.mocap_pos[self.target], self.data.mocap_quat[self.target] = pos, quat
        adr = self.model.joint("hand_joint").qposadr[0]
        self.data.qpos[adr : adr + 7] = [*pos, *quat]
        for side in "ab":
            self.data.qpos[self.model.joint(f"finger_{side}_joint").qposadr[0]] = width / 2
        self.width = width
        self.data.ctrl[:] = width / 2
        mujoco.mj_forward(self.model, self.data)

    def move(self, pos: np.ndarray, seconds: float, width: float | None = None) -> None:
        """Go to ``pos`` and open to ``width`` along straight lines, arriving after 80% of ``seconds``."""
        start, w0, w1 = self.data.mocap_pos[self.target].copy(), self.width, self.width if width is None else width
        steps = round(seconds / self.model.opt.timestep)
        for i in range(steps):
            t = min(1.0, (i + 1) / (0.8 * steps))
            self.data.mocap_pos[self.target] = start + (np.asarray(pos) - start) * t
            self.data.ctrl[:] = (w0 + (w1 - w0) * t) / 2
            mujoco.mj_step(self.model, self.data)
        self.width = w1

    @property
    def opening(self) -> float:
        return sum(self.data.qpos[self.model.joint(f"finger_{s}_joint").qposadr[0]] for s in "ab")


def _up(height: float) -> np.ndarray:
    return np.array([0.0, 0.0, height])


def _along_x(distance: float) -> np.ndarray:
    return np.array([distance, 0.0, 0.0])


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    return quat


@pytest.mark.parametrize("category", OBJECTS)
def test_object_comes_to_rest_on_the_table(category: str) -> None:
    model, data, part, _ = _build(category)
    body = model.body(part.body).id
    start = data.xpos[body].copy()
    _step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert np.linalg.norm(data.xpos[body] - start) < 0.005, "object drifted or fell"
    assert data.xpos[body][2] > TABLE_TOP - 0.002, "object sank into the table"
    assert part.movable and model.joint(f"{part.name}_joint").type == mujoco.mjtJoint.mjJNT_FREE


@pytest.mark.parametrize("category", OBJECTS)
def test_object_grasp_hint_fits_the_gripper(category: str) -> None:
    model, data, part, _ = _build(category)
    site = model.site(part.grasp_sites["grasp"]).id
    assert 0.0 < part.extra["grasp_width"] <= 0.07
    assert "grasp_yaw" in part.extra
    assert model.site_bodyid[site] == model.body(part.body).id
    assert 0.0 < data.site_xpos[site][2] - TABLE_TOP < part.height
    mass = model.body_subtreemass[model.body(part.body).id]
    assert 0.03 <= mass <= 1.0, f"implausible mass {mass:.3f} kg"


@pytest.mark.parametrize("category", OBJECTS)
def test_top_down_grasp_at_the_hint_lifts_the_object(category: str) -> None:
    model, data, part, _ = _build(category, hand=True)
    hand, body = _Hand(model, data), model.body(part.body).id
    grasp = data.site_xpos[model.site(part.grasp_sites["grasp"]).id].copy()
    start = data.xpos[body].copy()
    hand.place(grasp + _up(0.12), np.array(geometry.yaw_quat(0.3 + part.extra["grasp_yaw"])))
    hand.move(grasp, 0.5)
    assert np.linalg.norm(data.xpos[body] - start) < 0.002, "the descending hand hit the object"
    hand.move(grasp, 0.4, width=-0.02)
    assert hand.opening == pytest.approx(part.extra["grasp_width"], abs=0.002), "fingers closed on something else"
    held = data.xpos[body] - data.xpos[hand.body]
    hand.move(grasp + _up(0.1), 1.0)
    assert data.xpos[body][2] - start[2] > 0.095
    assert np.linalg.norm(data.xpos[body] - data.xpos[hand.body] - held) < 0.005, "object slipped in the grasp"


@pytest.mark.parametrize("category", FIXTURES)
def test_fixture_is_mocap_and_stays_put(category: str) -> None:
    model, data, part, _ = _build(category)
    body = model.body(part.body).id
    assert not part.movable
    assert model.body_mocapid[body] >= 0
    assert model.body_jntnum[body] == 0
    start = data.xpos.copy()
    _step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert np.allclose(data.xpos, start, atol=0.005), "a fixture or one of its parts moved on its own"


@pytest.mark.parametrize("category", catalog.CATEGORIES)
def test_sites_and_joints_named_by_the_part_exist(category: str) -> None:
    model, _, part, _ = _build(category)
    assert part.top_site == f"{part.name}_top" and part.regions["top"] == part.top_site
    for local, site in part.regions.items():
        assert site == f"{part.name}_{local}"
        s = model.site(site)
        assert s.type == mujoco.mjtGeom.mjGEOM_BOX and s.group == 3 and s.rgba[3] == 0.0
        assert np.all(s.size > 0)
    for articulation in part.articulations.values():
        joint = model.joint(articulation.joint)
        assert joint.name.startswith(f"{part.name}_") and joint.name.endswith("_joint")
        assert joint.limited and joint.range[0] <= articulation.closed_at < articulation.open_at <= joint.range[1]
        assert model.dof_frictionloss[joint.dofadr[0]] > 0 and model.dof_damping[joint.dofadr[0]] > 0
        model.site(articulation.handle_site)
    for site in part.grasp_sites.values():
        model.site(site)


@pytest.mark.parametrize("category", ["kitchen_table", "table", "living_room_table", "study_table"])
def test_table_top_is_at_the_table_height(category: str) -> None:
    spec = mujoco.MjSpec()
    part = catalog.builder_for(category)(spec, "t", (0.0, 0.0, 0.0), 0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert part.height == pytest.approx(TABLE_TOP)
    assert _inside(model, data, part.top_site, np.array([0.1, 0.1, TABLE_TOP]))
    top = max(data.geom_xpos[g][2] + model.geom_size[g][2] for g in range(model.ngeom))
    assert top == pytest.approx(TABLE_TOP)


@pytest.mark.parametrize(("category", "regions"), sorted(LIBERO_REGIONS.items()))
def test_libero_regions_exist(category: str, regions: tuple[str, ...]) -> None:
    model, _, part, _ = _build(category)
    for region in regions:
        model.site(part.regions[region])


@pytest.mark.parametrize(("category", "out"), [("cabinet", 0.12), ("wooden_cabinet", 0.15), ("white_cabinet", 0.15)])
def test_drawers_stay_closed_and_stay_open(category: str, out: float) -> None:
    model, data, part, _ = _build(category)
    drawers = [part.articulations[r] for r in ("top_region", "middle_region", "bottom_region")]
    assert all(d.kind == "drawer" for d in drawers)
    _step(model, data)
    for drawer in drawers:
        assert _joint_value(model, data, drawer.joint) <= drawer.closed_at
        _set_joint(model, data, drawer.joint, out)
    _step(model, data)
    for drawer in drawers:
        assert abs(_joint_value(model, data, drawer.joint) - out) < 0.01
        assert _joint_value(model, data, drawer.joint) >= drawer.open_at


def test_libero_cabinets_are_libero_sized_and_face_minus_y_at_yaw_zero() -> None:
    """LIBERO's cabinet asset: 24 x 19 x 22 cm, drawers out 16 cm, open from 14 cm, its front toward -y; its files'
    yaws are written for that, so the same yaw must face the same way here."""
    for category in ("wooden_cabinet", "white_cabinet"):
        model, data, part, _ = _build(category, yaw=0.0)
        drawer = part.articulations["top_region"]
        assert drawer.open_at == pytest.approx(0.14) and part.height == pytest.approx(0.235)
        assert model.jnt_range[model.joint(drawer.joint).id][1] == pytest.approx(0.16)
        x0, y0, x1, y1 = part.outline
        assert (x1 - x0, -y0) == pytest.approx((0.24, 0.095 + 0.032)) and y1 == pytest.approx(0.095)
        site = model.site(part.regions["top_region"]).id
        closed = data.site_xpos[site].copy()
        _set_joint(model, data, drawer.joint, 0.1)
        assert data.site_xpos[site] - closed == pytest.approx([0.0, -0.1, 0.0], abs=1e-6)


def test_drawer_opens_toward_the_robot_and_its_region_moves_with_it() -> None:
    model, data, part, _ = _build("cabinet")
    site = model.site(part.regions["top_region"]).id
    closed = data.site_xpos[site].copy()
    _set_joint(model, data, part.articulations["top_region"].joint, 0.12)
    moved = data.site_xpos[site] - closed
    assert moved == pytest.approx([-0.12, 0.0, 0.0], abs=1e-6), "with yaw pi the drawer should come out toward -x"


@pytest.mark.parametrize("region", ["top_region", "middle_region", "bottom_region"])
def test_object_dropped_into_an_open_drawer_ends_inside_it(region: str) -> None:
    model, data, part, (cube,) = _build("cabinet", "cube")
    drawer = part.articulations[region]
    _set_joint(model, data, drawer.joint, 0.12)
    # the front of the drawer (site +x) is the part that has come out of the carcass
    _set_free(model, data, cube, _site_point(model, data, part.regions[region], (0.6, 0.0, -0.6)))
    _step(model, data)
    assert _inside(model, data, part.regions[region], _bottom(model, data, cube))
    data.qfrc_applied[model.joint(drawer.joint).dofadr[0]] = -6.0  # push it shut: the cube rides along inside
    _step(model, data, 1.5)
    assert _joint_value(model, data, drawer.joint) <= drawer.closed_at
    assert _inside(model, data, part.regions[region], _bottom(model, data, cube))


@pytest.mark.parametrize("region", ["top_region", "middle_region", "bottom_region"])
def test_drawer_opens_with_a_front_grasp_and_closes_with_a_push(region: str) -> None:
    model, data, part, _ = _build("cabinet", hand=True)
    drawer, hand = part.articulations[region], _Hand(model, data)
    bar = data.site_xpos[model.site(drawer.handle_site).id].copy()
    hand.place(bar - _along_x(0.06), _quat(FRONT_GRASP), width=0.04)
    hand.move(bar, 0.4)
    hand.move(bar, 0.3, width=-0.02)
    assert hand.opening == pytest.approx(part.extra[f"{region}_handle_width"], abs=0.002)
    hand.move(bar - _along_x(0.14), 1.2)
    hand.move(bar - _along_x(0.14), 0.2, width=0.04)
    hand.move(bar - _along_x(0.25), 0.4)
    assert _joint_value(model, data, drawer.joint) > drawer.open_at
    hand.move(bar - _along_x(0.25), 0.2, width=0.0)
    hand.move(bar + _along_x(0.02), 1.2)
    assert _joint_value(model, data, drawer.joint) < drawer.closed_at


def test_bowl_fits_a_drawer_pulled_out_far() -> None:
    model, data, part, (bowl,) = _build("cabinet", "akita_black_bowl")
    _set_joint(model, data, part.articulations["top_region"].joint, 0.17)
    _set_free(model, data, bowl, _site_point(model, data, part.regions["top_region"], (0.35, 0.0, -0.7)))
    _step(model, data)
    assert _inside(model, data, part.regions["top_region"], _bottom(model, data, bowl))


@pytest.mark.parametrize(
    ("container", "region", "item", "where"),
    [
        ("basket", "contain_region", "cube", (0.0, 0.0, 0.3)),
        ("basket", "contain_region", "akita_black_bowl", (0.0, 0.0, -0.4)),
        ("wooden_tray", "contain_region", "cream_cheese", (0.0, 0.0, 1.0)),
        ("bowl_drainer", "left_region", "cube", (0.0, 0.0, 0.2)),
        ("bowl_drainer", "right_region", "cube", (0.0, 0.0, 0.2)),
        ("desk_caddy", "back_contain_region", "black_book", (0.0, 0.0, -0.8)),
        ("desk_caddy", "front_contain_region", "cube", (0.0, 0.0, 0.0)),
        ("desk_caddy", "left_contain_region", "cube", (0.0, 0.0, 0.0)),
        ("desk_caddy", "right_contain_region", "cube", (0.0, 0.0, 0.0)),
        ("wooden_two_layer_shelf", "top_region", "ketchup", (0.0, 0.0, -0.9)),
        ("wooden_two_layer_shelf", "bottom_region", "alphabet_soup", (0.0, 0.0, -0.9)),
        ("flat_stove", "cook_region", "moka_pot", (0.0, 0.0, -0.5)),
        ("wine_rack", "top_region", "wine_bottle", (0.0, 0.0, -0.3)),
        ("microwave", "heating_region", "porcelain_mug", (0.0, 0.0, -0.9)),
    ],
)
def test_object_put_in_a_region_ends_inside_it(
    container: str, region: str, item: str, where: tuple[float, float, float]
) -> None:
    """``where``: the drop point in the region's frame, as fractions of its half sizes."""
    model, data, part, (obj,) = _build(container, item)
    if "door" in part.articulations:
        _set_joint(model, data, part.articulations["door"].joint, 1.5)
    _step(model, data, 0.3)  # let a movable container settle first
    _set_free(model, data, obj, _site_point(model, data, part.regions[region], where))
    _step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert _inside(model, data, part.regions[region], _bottom(model, data, obj))


def test_bowl_rests_on_a_plate_and_a_bowl_stacks_in_it() -> None:
    model, data, plate, (bowl, other) = _build("plate", "akita_black_bowl", "white_bowl")
    _set_free(model, data, bowl, _site_point(model, data, plate.top_site, (0.0, 0.0, 0.5)))
    _step(model, data)
    _set_free(model, data, other, data.xpos[model.body(bowl.body).id] + _up(0.03))
    _step(model, data)
    assert _inside(model, data, plate.top_site, _bottom(model, data, bowl))
    assert _inside(model, data, bowl.top_site, _bottom(model, data, other))


def test_stove_knob_stays_where_it_is_set() -> None:
    model, data, part, _ = _build("flat_stove")
    knob = part.articulations["knob"]
    assert knob.kind == "knob" and knob.open_at == pytest.approx(0.5) and knob.closed_at == pytest.approx(0.1)
    joint = model.joint(knob.joint)
    assert joint.type == mujoco.mjtJoint.mjJNT_HINGE and np.allclose(joint.axis, [0.0, 0.0, 1.0])
    _step(model, data)
    assert _joint_value(model, data, knob.joint) <= knob.closed_at
    _set_joint(model, data, knob.joint, 0.8)
    _step(model, data)
    assert abs(_joint_value(model, data, knob.joint) - 0.8) < 0.01


@pytest.mark.parametrize("yaw", [0.0, math.pi])
def test_stove_knob_turns_on_when_its_lever_is_pushed(yaw: float) -> None:
    model, data, part, _ = _build("flat_stove", hand=True, yaw=yaw)
    knob, hand = part.articulations["knob"], _Hand(model, data)
    lever = data.site_xpos[model.site(knob.handle_site).id].copy()
    side = data.xmat[model.body(part.body).id].reshape(3, 3)[:, 1]  # the fixture's +y, where the lever turns on
    start = lever - 0.03 * side
    hand.place(start + _up(0.08), np.array(geometry.yaw_quat(yaw + math.pi / 2)), width=0.0)
    hand.move(start, 0.4)
    hand.move(start + 0.065 * side, 1.0)
    hand.move(start + 0.065 * side + _up(0.1), 0.4)
    assert _joint_value(model, data, knob.joint) > knob.open_at


def _door_normal(model: mujoco.MjModel, data: mujoco.MjData, part: Part) -> np.ndarray:
    """The microwave door's outward normal (horizontal, world): the door body's +x."""
    door = model.joint(part.articulations["door"].joint).bodyid[0]
    normal = data.xmat[door].reshape(3, 3)[:, 0].copy()
    normal[2] = 0.0
    return normal / np.linalg.norm(normal)


def test_microwave_is_libero_sized_and_faces_minus_y_at_yaw_zero() -> None:
    """LIBERO's microwave asset: 34.5 x 22 x 19 cm, its door toward -y, open from 75 of its 120 degrees."""
    model, data, part, _ = _build("microwave", yaw=0.0)
    door = part.articulations["door"]
    assert _door_normal(model, data, part) == pytest.approx([0.0, -1.0, 0.0], abs=1e-9)
    assert part.height == pytest.approx(0.19) and door.open_at == pytest.approx(1.3)
    assert model.jnt_range[model.joint(door.joint).id][1] == pytest.approx(2.094)
    x0, _, x1, _ = part.outline
    assert x1 - x0 == pytest.approx(0.345)


def test_microwave_door_opens_when_its_handle_is_pulled_along_its_arc() -> None:
    model, data, part, _ = _build("microwave", hand=True)
    door, hand = part.articulations["door"], _Hand(model, data)
    bar = data.site_xpos[model.site(door.handle_site).id].copy()
    normal = _door_normal(model, data, part)
    tangent = np.cross([0.0, 0.0, 1.0], normal)
    pointing = np.column_stack([np.cross(tangent, -normal), tangent, -normal])  # at the door, fingers along it
    hand.place(bar + normal * 0.06, _quat(pointing), width=0.04)
    hand.move(bar, 0.4)
    hand.move(bar, 0.3, width=-0.02)
    joint = model.joint(door.joint).id
    hinge, about_z = data.xanchor[joint].copy(), data.xaxis[joint][2]
    arm = (bar - hinge)[:2]
    for q in np.linspace(0.0, 1.6, 33)[1:]:  # the joint's positive direction opens it: about world z by q * about_z
        c, s = math.cos(q * about_z), math.sin(q * about_z)
        swung = np.array([c * arm[0] - s * arm[1], s * arm[0] + c * arm[1]])
        hand.move(np.array([*(hinge[:2] + swung), bar[2]]), 0.08)
    assert _joint_value(model, data, door.joint) > door.open_at


def test_microwave_door_stays_closed_and_stays_open() -> None:
    model, data, part, _ = _build("microwave")
    door = part.articulations["door"]
    _step(model, data)
    assert _joint_value(model, data, door.joint) <= door.closed_at
    handle = model.site(door.handle_site).id
    normal = _door_normal(model, data, part)
    closed = data.site_xpos[handle].copy()
    _set_joint(model, data, door.joint, 1.5)
    assert (data.site_xpos[handle] - closed) @ normal > 0.1, "the door swings out, away from the cavity"
    _step(model, data)
    assert abs(_joint_value(model, data, door.joint) - 1.5) < 0.01


def test_unknown_category_lists_the_known_ones() -> None:
    with pytest.raises(KeyError) as raised:
        catalog.builder_for("flux_capacitor")
    assert isinstance(raised.value, catalog.UnknownCategoryError)
    message = str(raised.value)
    assert "flux_capacitor" in message
    assert ", ".join(sorted(catalog.CATEGORIES)) in message
    with pytest.raises(catalog.UnknownCategoryError):
        catalog.is_fixture("flux_capacitor")


def test_catalog_covers_libero_and_generic_names() -> None:
    fixtures = {
        "kitchen_table",
        "table",
        "living_room_table",
        "study_table",
        "floor",
        "wooden_cabinet",
        "white_cabinet",
        "flat_stove",
        "microwave",
        "wine_rack",
        "wooden_two_layer_shelf",
        "desk_caddy",
        "cabinet",
        "stove",
    }
    objects = {
        "akita_black_bowl",
        "white_bowl",
        "plate",
        "glazed_rim_porcelain_ramekin",
        "porcelain_mug",
        "red_coffee_mug",
        "white_yellow_mug",
        "alphabet_soup",
        "tomato_sauce",
        "ketchup",
        "bbq_sauce",
        "salad_dressing",
        "new_salad_dressing",
        "cream_cheese",
        "butter",
        "milk",
        "orange_juice",
        "chocolate_pudding",
        "cookies",
        "wine_bottle",
        "moka_pot",
        "chefmate_8_frypan",
        "black_book",
        "yellow_book",
        "basket",
        "wooden_tray",
        "bowl_drainer",
        "cube",
        "block",
        "red_cube",
        "green_cube",
        "blue_cube",
        "bowl",
        "mug",
        "can",
        "bottle",
        "box",
        "book",
        "pot",
        "pan",
        "tray",
    }
    assert all(catalog.is_fixture(c) for c in fixtures)
    assert not any(catalog.is_fixture(c) for c in objects)
    assert set(catalog.CATEGORIES) == fixtures | objects
    assert list(catalog.CATEGORIES) == sorted(catalog.CATEGORIES)
    assert catalog.builder_for("Akita_Black_Bowl") is catalog.builder_for("akita_black_bowl")
