"""What a simulated video is filmed against: the table's surface, walls around it, the light.

A plan built from one video should not depend on how that video looked, only on what the hand
did with the objects; to measure it, one task is filmed from several viewpoints against several
backgrounds (``reel record-video --source sim:TASK --background NAME``) and the plans'
executions compared. A background retextures the table and stands walls behind it, all visual
only (they collide with nothing and are in no part's segmentation: background pixels), in the
video's own model; the robot's scene is never changed, so the robot executes in the scene it
always sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from roboreel.schemas.video import VideoSourceError

from .world.scene import TABLE_TOP, Look

#: A MuJoCo builtin texture (flat, gradient, checker) and its two colours (RGB in [0, 1]).
Texture = tuple[str, tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class Background:
    table: Texture | None  # the table's surface (None: the scene's own)
    wall: Texture | None  # three walls behind and beside the table (None: none)
    light: float = 0.7  # the key light's diffuse intensity

    def look(self) -> Look:
        return Look(light_diffuse=self.light)


#: The backgrounds by name; "plain" is the robot's own scene.
BACKGROUNDS = {
    "plain": Background(None, None),
    "wood": Background(("gradient", (0.55, 0.38, 0.22), (0.38, 0.25, 0.13)), ("flat", (0.86, 0.82, 0.72), (0, 0, 0))),
    "checker": Background(("checker", (0.75, 0.75, 0.75), (0.45, 0.45, 0.48)), ("flat", (0.30, 0.42, 0.62), (0, 0, 0))),
    "dark": Background(
        ("flat", (0.16, 0.17, 0.20), (0, 0, 0)), ("checker", (0.22, 0.32, 0.24), (0.16, 0.24, 0.18)), light=0.55
    ),
}
_BUILTIN = {
    "flat": mujoco.mjtBuiltin.mjBUILTIN_FLAT,
    "gradient": mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
    "checker": mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
}
WALL_DISTANCE = 1.1  # m from the table's centre to each wall
WALL_HEIGHT = 1.4  # m above the table top


def background(name: str) -> Background:
    if name not in BACKGROUNDS:
        raise VideoSourceError(f"unknown background {name!r}; known: {', '.join(BACKGROUNDS)}")
    return BACKGROUNDS[name]


def _material(spec: mujoco.MjSpec, name: str, texture: Texture, repeat: float) -> str:
    builtin, rgb1, rgb2 = texture
    spec.add_texture(name=f"{name}_texture", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=_BUILTIN[builtin],
                     rgb1=list(rgb1), rgb2=list(rgb2), width=64, height=64)  # fmt: skip
    material = spec.add_material(name=f"{name}_material", texrepeat=[repeat, repeat])
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_texture"
    return material.name


def dress(spec: mujoco.MjSpec, table_body: str, look: Background) -> None:
    """Retexture the geoms of ``table_body`` and stand the walls of ``look`` in ``spec`` (before it is compiled)."""
    if look.table is not None:
        material = _material(spec, "scenery_table", look.table, 6.0)
        for geom in spec.body(table_body).geoms:
            geom.material, geom.rgba = material, [1.0, 1.0, 1.0, 1.0]
    if look.wall is None:
        return
    material = _material(spec, "scenery_wall", look.wall, 4.0)
    half, z = WALL_DISTANCE, (TABLE_TOP + WALL_HEIGHT) / 2  # from the floor up
    visual = {"contype": 0, "conaffinity": 0, "material": material, "type": mujoco.mjtGeom.mjGEOM_BOX}
    size_x, size_y = [0.01, half, z], [half, 0.01, z]
    # a body of their own, added last: geoms of the world body come first in the model and would renumber the scene's
    walls = spec.worldbody.add_body(name="scenery")
    for i, (pos, size) in enumerate([((half, 0, z), size_x), ((0, half, z), size_y), ((0, -half, z), size_y)]):
        walls.add_geom(name=f"scenery_wall_{i}", pos=list(pos), size=size, **visual)
