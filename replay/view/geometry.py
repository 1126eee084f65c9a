"""The world as the episode's MuJoCo model builds it: fixtures and objects drawn as their geoms, logged once.

A simulated episode carries its compiled scene (``model.xml``) as an attachment and each
part's pose (``<robot>/object_states``, one ``object/<name>`` frame per part, posed by
``scene.object_poses``). Here the model's geoms are read with MuJoCo and logged ONCE, as
static rerun geometry in those frames, so the view shows where the bowl went and no mesh is
logged per frame: boxes, cylinders, capsules, spheres and ellipsoids as rerun's own
archetypes, planes as flat boxes, meshes as ``Mesh3D`` (normals from trimesh).

What is drawn: every body in the subtree of a part's root body (its name is the part's, as
``object_states`` names it), placed in the part's frame with its pose relative to the root
in the model, and the world body's own geoms (floor, pedestal) in ``world``. Not drawn: the
robot (rerun's URDF loader draws it from its description), geoms that are invisible
(alpha 0) and collision-only duplicates (group 3 and above, MuJoCo's convention, where the
body has visible geoms of a lower group).

MuJoCo is imported here only, when an episode carries a model: ``reel view`` on a machine
without it still shows everything else and names the world it could not draw.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import rerun as rr

from .kinematics import rotate

MODEL_ATTACHMENT = "model.xml"
COLLISION_GROUP = 3  # geoms of this group and above are collision-only where a body has visible ones too
_FLAT = 1e-3  # half thickness of a plane drawn as a box, metres


@dataclass(frozen=True)
class Geom:
    """One geom in its frame: ``kind`` is MuJoCo's type name (box, cylinder, ...); ``size`` MuJoCo's sizes."""

    frame: str
    kind: str
    size: np.ndarray
    pos: np.ndarray
    quat: np.ndarray  # x, y, z, w (rerun's order)
    rgba: np.ndarray  # uint8
    mesh: int = -1  # MuJoCo's mesh id for a mesh geom


class WorldModel:
    """The drawable geoms of an episode's MuJoCo model, by the frame they are drawn in."""

    def __init__(self, xml: str) -> None:
        import mujoco  # only a simulated episode's view needs it: see the module docstring

        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)  # bodies at the model's default pose, for relative placements

    @classmethod
    def from_attachments(cls, attachments: dict[str, tuple[str, bytes]], notes: list[str]) -> WorldModel | None:
        """The episode's model, or None with a note saying why its world is not drawn (no model attached, MuJoCo
        not installed, a model that does not compile here, e.g. its meshes are not on this machine)."""
        if MODEL_ATTACHMENT not in attachments:
            return None
        try:
            return cls(attachments[MODEL_ATTACHMENT][1].decode())
        except ImportError:
            notes.append(f"the world is not drawn: its {MODEL_ATTACHMENT} needs mujoco (`pip install mujoco`)")
        except ValueError as exc:  # MuJoCo's compile errors
            notes.append(f"the world is not drawn: its {MODEL_ATTACHMENT} does not compile here ({exc})")
        return None

    def geoms(self, parts: Iterable[str], world_frame: str, *, articulated: bool = True) -> list[Geom]:
        """The geoms of the named parts' body trees and of the world body. Each is placed in its part's frame
        (``object/<part>``), or, when ``articulated``, in the frame of the body that moves it on a joint of its own
        (``object/<part>/<body>``: a drawer, a door, a knob; see :meth:`links`)."""
        m, mujoco = self.model, self._mujoco
        roots = self._roots(parts)
        frames = {**roots, **(self.links(parts) if articulated else {})}
        out = []
        for g in self._visible():
            body = int(m.geom_bodyid[g])
            root = body
            while root not in frames and root != 0:
                root = int(m.body_parentid[root])
            if root == 0 and body != 0:
                continue  # the robot's, or a body no state poses
            frame = frames.get(root, world_frame)
            pos, quat = self._relative(g, root)
            rgba = np.clip(np.rint(m.geom_rgba[g] * 255), 0, 255).astype(np.uint8)
            kind = mujoco.mjtGeom(m.geom_type[g]).name.removeprefix("mjGEOM_").lower()
            out.append(Geom(frame, kind, m.geom_size[g].copy(), pos, quat, rgba, int(m.geom_dataid[g])))
        return out

    def _roots(self, parts: Iterable[str]) -> dict[int, str]:
        """Body id -> frame of each named part's root body (the body ``object_states`` poses)."""
        m, mujoco = self.model, self._mujoco
        roots = {}
        for name in parts:
            body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            if body >= 0:
                roots[body] = f"object/{name}"
        return roots

    def links(self, parts: Iterable[str]) -> dict[int, str]:
        """Body id -> frame of each body inside a part that a joint of its own moves (a drawer, a door, a knob):
        ``object_states`` poses only the part, so these are posed from the simulator's joints (:meth:`link_poses`)."""
        return {body: frame for body, (_, frame) in self._links(parts).items()}

    def _links(self, parts: Iterable[str]) -> dict[int, tuple[int, str]]:
        """Body id -> (its part's root body, its frame), for the bodies :meth:`links` names."""
        m, mujoco = self.model, self._mujoco
        roots = self._roots(parts)
        out = {}
        for body in range(1, m.nbody):
            if body in roots or m.body_jntnum[body] == 0:
                continue
            root = int(m.body_parentid[body])
            while root not in roots and root != 0:
                root = int(m.body_parentid[root])
            if root in roots:
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body_{body}"
                out[body] = (root, f"{roots[root]}/{name}")
        return out

    def link_poses(self, parts: Iterable[str], qpos: np.ndarray) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
        """Link frame -> (its part's frame, translations, quaternions xyzw) for each row of ``qpos`` (n, nq): the
        moving bodies of the parts, relative to their part, as the simulator's joints put them."""
        m, mujoco = self.model, self._mujoco
        roots, links = self._roots(parts), self._links(parts)
        if not links:
            return {}
        if qpos.shape[1] != m.nq:
            raise ValueError(f"the states hold {qpos.shape[1]} joint positions, the model {m.nq}")
        data = mujoco.MjData(m)
        xyz = {b: np.empty((len(qpos), 3)) for b in links}
        xyzw = {b: np.empty((len(qpos), 4)) for b in links}
        wxyz = np.empty(4)
        for row, values in enumerate(qpos):
            data.qpos[:] = values
            mujoco.mj_kinematics(m, data)
            for body, (root, _) in links.items():
                root_rot = data.xmat[root].reshape(3, 3)
                xyz[body][row] = root_rot.T @ (data.xpos[body] - data.xpos[root])
                mujoco.mju_mat2Quat(wxyz, (root_rot.T @ data.xmat[body].reshape(3, 3)).flatten())
                xyzw[body][row] = np.roll(wxyz, -1)
        return {frame: (roots[root], xyz[body], xyzw[body]) for body, (root, frame) in links.items()}

    def _visible(self) -> list[int]:
        m = self.model
        lowest = defaultdict(lambda: COLLISION_GROUP)
        for g in range(m.ngeom):
            if m.geom_rgba[g, 3] > 0:
                lowest[int(m.geom_bodyid[g])] = min(lowest[int(m.geom_bodyid[g])], int(m.geom_group[g]))
        return [
            g
            for g in range(m.ngeom)
            if m.geom_rgba[g, 3] > 0
            and (m.geom_group[g] < COLLISION_GROUP or lowest[int(m.geom_bodyid[g])] >= COLLISION_GROUP)
        ]

    def _relative(self, geom: int, root: int) -> tuple[np.ndarray, np.ndarray]:
        """The geom's pose in its root body's frame (the world's for root 0), from the model's default pose."""
        d, mujoco = self.data, self._mujoco
        root_rot = d.xmat[root].reshape(3, 3)
        pos = root_rot.T @ (d.geom_xpos[geom] - d.xpos[root])
        rot = root_rot.T @ d.geom_xmat[geom].reshape(3, 3)
        wxyz = np.zeros(4)
        mujoco.mju_mat2Quat(wxyz, rot.flatten())
        return pos, np.roll(wxyz, -1)

    def mesh(self, mesh: int) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        v0, nv = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        f0, nf = m.mesh_faceadr[mesh], m.mesh_facenum[mesh]
        return m.mesh_vert[v0 : v0 + nv].copy(), m.mesh_face[f0 : f0 + nf].copy()


def log_world(rec: rr.RecordingStream, entity: str, world: WorldModel, parts: Iterable[str], world_frame: str) -> str:
    """Log the parts' and the world's geoms once, static, one entity per frame and kind; says what was drawn."""
    by_frame: dict[tuple[str, str], list[Geom]] = defaultdict(list)
    for geom in world.geoms(parts, world_frame):
        by_frame[(geom.frame, geom.kind)].append(geom)
    for (frame, kind), geoms in by_frame.items():
        part = "fixed" if frame == world_frame else frame.removeprefix("object/")
        path = f"{entity}/{rr.escape_entity_path_part(part)}"
        for name, archetype in _archetypes(world, kind, geoms):
            rec.log(f"{path}/{name}", archetype, rr.CoordinateFrame(frame), static=True)
    # a moving body's place until the simulator's states say otherwise (scene.fixture_joints): the model's own
    for frame, (part, xyz, xyzw) in world.link_poses(parts, world.model.qpos0[None]).items():
        rec.log(
            f"{entity}/tf_default/{rr.escape_entity_path_part(frame.removeprefix('object/'))}",
            rr.Transform3D(translation=xyz[0], quaternion=xyzw[0], parent_frame=part, child_frame=frame),
            static=True,
        )
    frames = {frame for frame, _ in by_frame}
    return f"{sum(map(len, by_frame.values()))} geoms in {len(frames)} frames"


def _archetypes(world: WorldModel, kind: str, geoms: list[Geom]) -> list[tuple[str, rr.AsComponents]]:
    size = np.array([g.size for g in geoms])
    pos = np.array([g.pos for g in geoms])
    quat = np.array([g.quat for g in geoms])
    colors = np.array([g.rgba for g in geoms])
    solid = rr.components.FillMode.Solid
    if kind in ("box", "plane"):
        half = size.copy() if kind == "box" else np.column_stack([size[:, 0], size[:, 1], np.full(len(size), _FLAT)])
        return [(kind, rr.Boxes3D(half_sizes=half, centers=pos, quaternions=quat, colors=colors, fill_mode=solid))]
    if kind == "cylinder":
        arch = rr.Cylinders3D(
            lengths=2 * size[:, 1], radii=size[:, 0], centers=pos, quaternions=quat, colors=colors, fill_mode=solid
        )
        return [(kind, arch)]
    if kind == "capsule":  # rerun's capsule runs from its translation along +z; MuJoCo's is centred on the geom
        axis = np.array([rotate(q, np.array([0.0, 0.0, 1.0])) for q in quat])
        start = pos - axis * size[:, 1:2]
        arch = rr.Capsules3D(
            lengths=2 * size[:, 1], radii=size[:, 0], translations=start, quaternions=quat, colors=colors
        )
        return [(kind, arch)]
    if kind in ("sphere", "ellipsoid"):
        half = np.repeat(size[:, :1], 3, axis=1) if kind == "sphere" else size.copy()
        return [(kind, rr.Ellipsoids3D(half_sizes=half, centers=pos, quaternions=quat, colors=colors, fill_mode=solid))]
    if kind == "mesh":
        return [(f"mesh_{i}", _mesh(world, g)) for i, g in enumerate(geoms)]
    return []  # heightfields and signed-distance geoms: none in roboreel's scenes


def _mesh(world: WorldModel, geom: Geom) -> rr.Mesh3D:
    import trimesh

    vertices, faces = world.mesh(geom.mesh)
    placed = rotate(geom.quat, vertices) + geom.pos
    mesh = trimesh.Trimesh(placed, faces, process=False)
    return rr.Mesh3D(
        vertex_positions=mesh.vertices,
        triangle_indices=mesh.faces,
        vertex_normals=mesh.vertex_normals,
        albedo_factor=geom.rgba,
    )


def workspace_bounds(
    world: WorldModel, poses: dict[str, tuple[np.ndarray, np.ndarray]], world_frame: str = "world"
) -> tuple[np.ndarray, np.ndarray]:
    """The box (min xyz, max xyz) around the parts' geoms at the given poses (part -> (xyz, quaternion xyzw)),
    planes left out: what the 3D view should frame."""
    corners = []
    for geom in world.geoms(poses, world_frame, articulated=False):
        if geom.kind == "plane" or geom.frame == world_frame:
            continue
        xyz, q = poses[geom.frame.removeprefix("object/")]
        extent = world.mesh(geom.mesh)[0] if geom.kind == "mesh" else geom.size[None]
        reach = float(np.linalg.norm(extent, axis=1).max())
        centre = np.asarray(xyz) + rotate(np.asarray(q), geom.pos)
        corners += [centre - reach, centre + reach]
    if not corners:
        raise ValueError("no part of the model has geoms at the given poses: nothing to frame")
    stacked = np.array(corners)
    return stacked.min(axis=0), stacked.max(axis=0)
