"""The OpenCV localization backend: each object found by its colour in every frame, for a video with no masks.

A real camera's frames come without the simulator's segmentation, and the learned segmenters
(Grounded-SAM, Cutie) need weights that are not here. What a plan needs of a mask is which
pixels are the object in each frame; an object of one distinct colour is found by it: each pixel
goes to the object whose colour (CIE Lab, lightness weighed half, so shading moves it less) it is
nearest, nearer than to any of the first frame's main colours that are none of the objects' (k-means) and
within ``settings.distance``; of that object's connected regions the one that overlaps
(or, lost, lies nearest to) its region in the frame before is kept, the object tracked from frame
to frame, and a region smaller than ``settings.smallest`` pixels is noise. Everything else is
background: the table's plane is then fitted to all but the objects' pixels. The demonstrator's
hand is not localized (a skin colour is a table colour), so a plan from this backend has no hand
contacts; its execution does not need them.

The colours come from where the video came from: a ``sim:`` video's from its task's scene (each
part's geoms' colour, read off the compiled model, never its segmentation), a real video's from
the user (``name=#rrggbb``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .video import Video, VideoError


@dataclass(frozen=True)
class ColourSettings:
    distance: float = 60.0  # Lab units (lightness halved): a pixel farther from every object's colour is none
    smallest: int = 6  # pixels: a region smaller is noise
    clusters: int = 8  # the first frame's main colours, the background's among them
    own: float = 45.0  # Lab units: a main colour this near an object's is that object as lit, not background


def _lab(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) Lab of uint8 RGB, lightness halved."""
    flat = np.asarray(rgb, dtype=np.uint8).reshape(-1, 1, 3)
    lab = cv2.cvtColor(flat, cv2.COLOR_RGB2LAB).reshape(*np.shape(rgb)[:-1], 3).astype(np.float32)
    lab[..., 0] *= 0.5
    return lab


def _prototypes(lab: np.ndarray, references: np.ndarray, settings: ColourSettings) -> tuple[np.ndarray, np.ndarray]:
    """The colours a pixel is matched to and whose each is (an object's index, or -1: background): the objects'
    own and the first frame's main colours (k-means in Lab), each of those the nearest object's when within
    ``settings.own`` of its colour (the object as lit: a shaded face, a white plate gone grey), else background's,
    so a pixel is an object's only when nearer to it than to anything else the frame shows."""
    pixels = lab.reshape(-1, 3).astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 0.5)
    cv2.setRNGSeed(0)
    _, _, centres = cv2.kmeans(pixels, settings.clusters, None, criteria, 3, cv2.KMEANS_PP_CENTERS)
    gaps = np.linalg.norm(centres[:, None] - references[None], axis=2)
    owners = np.where(gaps.min(axis=1) < settings.own, gaps.argmin(axis=1), -1)
    return np.concatenate([references, centres]), np.concatenate([np.arange(len(references)), owners])


def _keep(region: np.ndarray, before: np.ndarray | None, smallest: int) -> np.ndarray:
    """Of ``region``'s connected parts, the one that overlaps ``before`` most (or, none overlapping, lies nearest its
    centre; without ``before``, the largest)."""
    count, labels, stats, centres = cv2.connectedComponentsWithStats(region.astype(np.uint8), connectivity=8)
    parts = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= smallest]
    if not parts:
        return np.zeros_like(region)
    if before is None or not before.any():
        best = max(parts, key=lambda i: stats[i, cv2.CC_STAT_AREA])
    else:
        overlap = {i: int((before & (labels == i)).sum()) for i in parts}
        if max(overlap.values()) > 0:
            best = max(parts, key=overlap.__getitem__)
        else:
            ys, xs = np.nonzero(before)
            centre = np.array([xs.mean(), ys.mean()])
            best = min(parts, key=lambda i: float(np.linalg.norm(centres[i] - centre)))
    return labels == best


def colour_masks(video: Video, colours: dict[str, tuple[int, int, int]], settings: ColourSettings = ColourSettings()):
    """``video`` with its segmentation found by colour (``colours``: each object's RGB, 0-255) in place of any it
    had; its ids are the objects'."""
    if not colours:
        raise VideoError(f"{video.path}: the colour backend needs each object's colour (name=#rrggbb)")
    names = list(colours)
    references = _lab(np.array([colours[n] for n in names], dtype=np.uint8))
    prototypes, owners = _prototypes(_lab(video.rgb[0]), references, settings)
    segmentation = np.zeros(video.rgb.shape[:3], dtype=np.int32)
    previous: dict[str, np.ndarray | None] = dict.fromkeys(names)
    for t, frame in enumerate(video.rgb):
        lab = _lab(frame)
        distances = np.linalg.norm(lab[:, :, None, :] - prototypes[None, None], axis=3)  # (H, W, prototypes)
        nearest, gap = owners[distances.argmin(axis=2)], distances.min(axis=2)
        for i, name in enumerate(names):
            region = _keep((nearest == i) & (gap < settings.distance), previous[name], settings.smallest)
            segmentation[t][region] = i + 1
            previous[name] = region if region.any() else previous[name]
    return replace(video, segmentation=segmentation, ids={n: i + 1 for i, n in enumerate(names)})


def parse_colours(texts: list[str]) -> dict[str, tuple[int, int, int]]:
    """``name=#rrggbb`` pairs, as ``reel imitate --colour`` takes them."""
    out = {}
    for text in texts:
        name, _, value = text.partition("=")
        value = value.strip().lstrip("#")
        if not name or len(value) != 6 or any(c not in "0123456789abcdefABCDEF" for c in value):
            raise VideoError(f"--colour {text!r}: NAME=#RRGGBB, e.g. red_cube_1=#c01010")
        out[name.strip()] = tuple(int(value[i : i + 2], 16) for i in (0, 2, 4))
    return out


def sim_colours(task: str, objects: list[str]) -> dict[str, tuple[int, int, int]]:
    """Each of ``objects``' colour in ``task``'s scene: the colour of its largest geom (its material's where it has
    one), from the compiled model, as the user would name a real object's."""
    from roboreel.control.tasks.registry import get_task
    from roboreel.control.world.scene import build_scene

    scene = build_scene(get_task(task))
    model = scene.model
    out = {}
    for name in objects:
        root = model.body(scene.parts[name].body).id
        bodies = {b for b in range(model.nbody) if _descends(model, b, root)}
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
        if not geoms:
            continue
        largest = max(geoms, key=lambda g: float(model.geom_rbound[g]))
        material = model.geom_matid[largest]
        rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[largest]
        out[name] = tuple(round(255 * float(c)) for c in rgba[:3])
    return out


def _descends(model, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return body == root
