"""ORION's plan from one RGB-D video: an Open-world Object Graph at each keyframe, in the table's frame.

The task's objects are localized on the first frame (the simulator's segmentation: the default
for ``sim:`` videos) and keypoints sampled in each object's mask are tracked through the video
(``tracking``) and lifted into 3-D with depth. The table's plane, fitted to the first frame's
table pixels, levels every cloud: in the plan +z is the table's normal and z = 0 its surface,
whatever the camera's pose. The keyframes are the change points of the keypoints' motion
(``keyframes``). At each keyframe the graph holds every object's coloured cloud (its mask at that
frame, back-projected), the keypoints of each object as point nodes with their 3-D trajectory to
the next keyframe, a contact edge between two objects whose clouds come within ``contact``
metres of each other, and the hand: its points that touch an object (an object-hand edge each),
its grip closed when an object it touches moves with it to the next keyframe (the video shows
no grip, and this is what a grip does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from roboreel.control.imitation.plane import table_plane
from roboreel.control.imitation.steps import contacts
from roboreel.control.tasks.registry import get_task
from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

from .keyframes import keyframes
from .tracking import Tracks, back_project, flow, track, track_in_masks
from .video import HAND, Video, VideoError

TRACKERS = {"lk": track, "flow": flow}


@dataclass(frozen=True)
class PlanSettings:
    keypoints: int = 40  # sampled in each object's mask on the first frame
    contact: float = 0.02  # m: two clouds this close touch (a 128 px camera samples a surface every 4-7 mm)
    penalty: float = 2.0  # the keyframes' change-point penalty (higher: fewer keyframes)
    carried: float = 0.02  # m: the hand's grip is closed at a keyframe when an object it touches moves this far next
    seed: int = 0
    tracker: str = "lk"  # lk: keypoints tracked by Lucas-Kanade (ORION's); flow: carried by dense optical flow

    def __post_init__(self) -> None:
        if self.tracker not in TRACKERS:
            raise VideoError(f"unknown tracker {self.tracker!r}; known: {', '.join(TRACKERS)}")


@dataclass(frozen=True)
class Levelling:
    """Camera-frame points to the table's frame: rotated so the table's normal is +z, shifted so it is at z = 0."""

    rotation: np.ndarray
    height: float

    def __call__(self, points: np.ndarray) -> np.ndarray:
        out = points @ self.rotation.T
        out[:, 2] += self.height
        return out


def task_objects(video: Video) -> list[str]:
    """The objects of the video's task that its segmentation names (the fixtures, the table among them, left out)."""
    objects = [o.name for o in get_task(video.task).objects] if video.task else [n for n in video.ids if n != HAND]
    named = [name for name in objects if name in video.ids]
    if not named:
        raise VideoError(f"{video.path}: none of the task's objects ({', '.join(objects)}) is in its segmentation")
    return named


def _cloud(video: Video, mask: np.ndarray, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of ``mask`` at ``frame`` with a depth reading, back-projected: (N, 3) camera frame, (N, 3) RGB."""
    ys, xs = np.nonzero(mask)
    points, ok = back_project(np.stack([xs, ys], axis=1).astype(np.float64), video.depth_mm[frame], video.matrix)
    return points[ok], video.rgb[frame][ys[ok], xs[ok]]


def levelling(video: Video, objects: list[str]) -> Levelling:
    """The table's frame, from the first frame: its table pixels (or, without one, all but the objects')."""
    table = [name for name in video.ids if name not in objects and "table" in name]
    if table:
        mask = np.isin(video.segmentation[0], [video.ids[name] for name in table])
    else:
        mask = ~np.isin(video.segmentation[0], [video.ids[name] for name in objects])
    points, _ = _cloud(video, mask, 0)
    plane = table_plane(points, above=np.zeros(3))  # the camera, at the origin of its frame, looks down at it
    return Levelling(plane.levelling(), plane.offset)


@dataclass(frozen=True)
class Keypoints:
    """The tracked keypoints of every object, in the table's frame."""

    owners: list[str]  # the object of each keypoint
    tracks: np.ndarray  # (frames, points, 3) metres
    visible: np.ndarray  # (frames, points): tracked, with a depth reading


def localize(video: Video, objects: list[str]) -> dict[str, np.ndarray]:
    """Each object's mask on the first frame (the simulator's segmentation); a video showing none is refused."""
    masks = {name: video.mask(name, 0) for name in objects}
    if not any(mask.any() for mask in masks.values()):
        raise VideoError(f"{video.path}: its first frame shows none of the task's objects ({', '.join(objects)}): "
                         "film the task where the camera sees them")  # fmt: skip
    return masks


def track_keypoints(video: Video, masks: dict[str, np.ndarray], settings: PlanSettings) -> list[tuple[str, Tracks]]:
    """Each object's keypoints, from its mask on the first frame, followed within its mask at every frame."""
    gray = video.gray()
    follow = TRACKERS[settings.tracker]
    return [(name, track_in_masks(gray, lambda t, name=name: masks[name] if t == 0 else video.mask(name, t),
                                  settings.keypoints, settings.seed, follow)) for name in masks]  # fmt: skip


def lift(video: Video, tracked: list[tuple[str, Tracks]], level: Levelling) -> Keypoints:
    """The keypoints in 3-D, each seen where it was tracked and has a depth reading."""
    owners, tracks, seen = [], [], []
    for name, found in tracked:
        lifted = [back_project(found.pixels[t], video.depth_mm[t], video.matrix) for t in range(len(video.stamps))]
        tracks.append(np.stack([level(points) for points, _ in lifted]))
        seen.append(found.visible & np.stack([ok for _, ok in lifted]))
        owners += [name] * found.pixels.shape[1]
    return Keypoints(owners, np.concatenate(tracks, axis=1), np.concatenate(seen, axis=1))


def graphs(
    video: Video, objects: list[str], level: Levelling, frames: list[int], points: Keypoints, settings: PlanSettings
) -> list[ObjectGraph]:
    """An object graph at each keyframe of ``frames``."""
    scenes = [_scene(video, objects, level, frame) for frame in frames]
    out = []
    for k, (frame, (clouds, colours, hand)) in enumerate(zip(frames, scenes, strict=True)):
        after = frames[k + 1] if k + 1 < len(frames) else frame
        graph = ObjectGraph(video_id=video.episode_id, keyframe=k, frame=frame)
        codec.set_ns(graph.timestamp, int(video.stamps[frame]))
        for name in objects:
            node = graph.objects.add(name=name)
            node.points.CopyFrom(codec.tensor(clouds[name].astype(np.float32)))
            node.colors.CopyFrom(codec.tensor(colours[name]))
        for i, owner in enumerate(points.owners):
            if points.visible[frame : after + 1, i].any():  # seen at the keyframe, or sampled anew before the next
                path = np.where(points.visible[frame : after + 1, i, None], points.tracks[frame : after + 1, i], np.nan)
                graph.points.add(object=owner).trajectory.CopyFrom(codec.tensor(path.astype(np.float32)))
        for a, b in contacts(clouds, settings.contact):
            graph.contacts.add(a=a, b=b)
        touched = _hand(graph, hand, clouds, settings.contact)
        moved = _moved(clouds, scenes[k + 1][0]) if k + 1 < len(frames) else {}
        target = max(moved, key=moved.get) if moved else None
        graph.hand.closed = target in touched and moved[target] > settings.carried
        out.append(graph)
    return out


def _scene(video: Video, objects: list[str], level: Levelling, frame: int):
    """Each object's cloud (levelled) and colours at ``frame``, and the hand's cloud (empty without one)."""
    clouds, colours = {}, {}
    for name in objects:
        cloud, colour = _cloud(video, video.mask(name, frame), frame)
        clouds[name], colours[name] = level(cloud), np.asarray(colour, dtype=np.uint8)
    hand = level(_cloud(video, video.mask(HAND, frame), frame)[0]) if HAND in video.ids else np.zeros((0, 3))
    return clouds, colours, hand


def _hand(graph: ObjectGraph, hand: np.ndarray, clouds: dict[str, np.ndarray], distance: float) -> set[str]:
    """The hand node's contact points (its points within ``distance`` of an object) and an edge to each object it
    touches; returns those objects."""
    touched, near = set(), np.zeros(len(hand), dtype=bool)
    for name, cloud in clouds.items():
        if len(cloud) and len(hand):
            gap, _ = cKDTree(cloud).query(hand, distance_upper_bound=distance)
            close = np.isfinite(gap)
            if close.any():
                touched.add(name)
                near |= close
                graph.contacts.add(a=name, b=HAND)
    graph.hand.contacts.CopyFrom(codec.tensor(hand[near].astype(np.float32).reshape(-1, 3)))
    return touched


def _moved(now: dict[str, np.ndarray], then: dict[str, np.ndarray]) -> dict[str, float]:
    """How far each object's cloud centre moves to the next keyframe (m)."""
    return {n: float(np.linalg.norm(then[n].mean(0) - now[n].mean(0))) for n in now if len(now[n]) and len(then[n])}


def build_plan(video: Video, settings: PlanSettings = PlanSettings()) -> list[ObjectGraph]:
    """The plan of ``video``: its stages one after another (``benchmarks/imitate.py`` times each)."""
    objects = task_objects(video)
    level = levelling(video, objects)
    points = lift(video, track_keypoints(video, localize(video, objects), settings), level)
    frames = keyframes(points.tracks, points.visible, settings.penalty)
    return graphs(video, objects, level, frames, points, settings)
