"""The default layout, built from what was logged: it leads with what a person looks at first.

Left to right: the cameras (colour beside depth, one row per camera), the 3D scene framed on
the workspace with the text records under it, then the plots in the order a demonstration is
read: joints, actions, gripper, the task predicates (as steps: they are true or false), the
skills a segmentation or a hierarchical policy found (a timeline track), and last the
operator's input (``teleop/command``, then ``<robot>/command``). Text records (the outcome,
the robot's log lines) go to a text panel: a plot of a text is an empty plot.

The 3D eye is set from the episode's own poses (the robot base in ``<robot>/tf`` and every
object state), so the table, the objects and the robot are in view whatever the task; rerun's
default eye sits on the bounding box of what it draws, the arm's meshes included, and cuts the
workspace off.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from roboreel.schemas.errors import RoboreelError

from ..episode_reader import EpisodeReader
from .importer import topic_entity
from .scene import WORLD_FRAME
from .series import SKILL_CHANGES
from .viewer import DESCRIPTION, EpisodeReport

#: Camera streams drawn, in the order they sit side by side (``<robot>/cameras/<name>/<stream>``).
CAMERA_STREAMS = ("rgb/compressed", "rgb", "depth", "segmentation")
#: The plot panels, in order: what the robot did, what the task says of it, what it was asked to do.
PANELS = ("joints", "actions", "gripper", "predicates", "skills", "operator", "command")
ACTION_TYPES = ("roboreel.Action", "roboreel.PolicyOutput")
#: How far the eye looks down on the workspace, and how much room it leaves around it.
EYE_ELEVATION = np.radians(35.0)
EYE_MARGIN = 2.6
#: When an episode's early poses are taken: a second after it began.
EARLY_NS = 1_000_000_000


@dataclass(frozen=True)
class Workspace:
    """Where things are, in the world frame: the robot bases and the objects (every pose they took)."""

    bases: np.ndarray  # (n, 3)
    objects: np.ndarray  # (m, 3)

    @classmethod
    def from_messages(cls, transforms: Iterable, objects: Iterable, cameras: Iterable[str] = ()) -> Workspace:
        """From ``FrameTransforms`` (the robot base: a child of the world frame that is no camera) and
        ``ObjectStates`` messages in the world frame."""
        skip = set(cameras)
        bases = {
            t.child_frame_id: (t.translation.x, t.translation.y, t.translation.z)
            for message in transforms
            for t in message.transforms
            if t.parent_frame_id == WORLD_FRAME and t.child_frame_id not in skip
        }
        points = [
            (o.pose.position.x, o.pose.position.y, o.pose.position.z)
            for message in objects
            if (message.frame_id or WORLD_FRAME) == WORLD_FRAME
            for o in message.objects
        ]
        return cls(np.array(list(bases.values()), float).reshape(-1, 3), np.array(points, float).reshape(-1, 3))

    @property
    def known(self) -> bool:
        return bool(len(self.bases) or len(self.objects))

    @classmethod
    def from_episode(cls, report: EpisodeReport) -> Workspace | None:
        """From an episode's ``<robot>/tf`` and its object states near its start and at its end (where the objects
        were and where they ended), found through the chunks' message indexes: decoding every state, or a whole
        chunk, would cost a long episode's view a tenth of a second or more. None when it cannot be read."""
        tf = [t.topic for t in report.topics if t.type_name == "foxglove.FrameTransforms"][:1]
        states = [t.topic for t in report.topics if t.type_name == "roboreel.ObjectStates"]
        try:
            with EpisodeReader(report.path) as reader:
                start, end = reader.time_span
                found = [(t, reader.latest_at(t, start + EARLY_NS)) for t in tf]
                found += [(t, reader.latest_at(t, ns)) for t in states for ns in (start + EARLY_NS, end)]
        except RoboreelError:
            return None
        transforms = [m.message for t, m in found if m is not None and t in tf]
        objects = [m.message for t, m in found if m is not None and t in states]
        return cls.from_messages(transforms, objects, cameras(report.topics))

    def merged(self, other: Workspace | None) -> Workspace:
        if other is None:
            return self
        return Workspace(np.vstack([self.bases, other.bases]), np.vstack([self.objects, other.objects]))

    def eye(self) -> rrb.EyeControls3D:
        """An orbit eye on the middle of the objects (per axis, the median of their poses: a fixture's origin on the
        floor does not pull it off the table), from the side facing the robot, far enough back that the robot bases
        and every object are in view."""
        points = np.vstack([self.bases, self.objects])
        target = np.median(self.objects if len(self.objects) else points, axis=0)
        radius = max(float(np.linalg.norm(points - target, axis=1).max()), 0.5)
        away = target[:2] - self.bases[:, :2].mean(axis=0) if len(self.bases) else np.array([1.0, 0.0])
        away = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-6 else np.array([1.0, 0.0])
        direction = np.array([*(np.cos(EYE_ELEVATION) * away), np.sin(EYE_ELEVATION)])
        return rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=target + EYE_MARGIN * radius * direction,
            look_target=target,
            eye_up=(0.0, 0.0, 1.0),
        )


def cameras(topics: Iterable) -> list[str]:
    """The camera names of ``<robot>/cameras/<name>/...`` topics, in name order."""
    return sorted({t.topic.split("/")[2] for t in topics if len(t.topic.split("/")) >= 4 and "/cameras/" in t.topic})


def _camera_rows(report: EpisodeReport) -> list[rrb.Horizontal]:
    """One row per camera: its streams side by side, colour first, then depth."""
    streams = {t.topic for t in report.topics}
    rows = []
    for camera in cameras(report.topics):
        topics = [
            (stream, topic)
            for stream in CAMERA_STREAMS
            if (topic := next((s for s in streams if s.endswith(f"/cameras/{camera}/{stream}")), None))
        ]
        views = [
            rrb.Spatial2DView(origin=report.base + topic_entity(topic), name=f"{camera} {stream}")
            for stream, topic in topics
        ]
        if views:
            rows.append(rrb.Horizontal(*views, name=camera))
    return rows


def _panels(report: EpisodeReport) -> dict[str, tuple[list[str], list[str]]]:
    """Each panel's entities in this report: those it shows and those it leaves out (as blueprint queries)."""
    panels: dict[str, tuple[list[str], list[str]]] = {name: ([], []) for name in PANELS}
    for t in report.topics:
        if not t.shown:
            continue
        entity = f"{report.base}/{t.plots}"
        if t.type_name == "roboreel.SkillSegment" or any(SKILL_CHANGES in shown for shown in t.shown):
            panels["skills"][0].append(f"{entity}/skill")  # a policy without skills has no track: no empty panel
        if t.type_name == "foxglove.JointStates":
            panels["gripper" if "gripper" in t.topic else "joints"][0].append(f"{entity}/**")
        elif t.type_name in ACTION_TYPES and t.topic.endswith("/command"):  # what a commander asked for
            panels["command"][0].append(f"{entity}/**")
        elif t.type_name in ACTION_TYPES:
            panels["actions"][0].append(f"{entity}/**")
            panels["actions"][1].extend([f"{entity}/gripper", f"{entity}/skill"])
            panels["gripper"][0].append(f"{entity}/gripper")
        elif t.type_name == "roboreel.TaskStatus":
            panels["predicates"][0].append(f"{entity}/**")
        elif t.type_name == "roboreel.TeleopCommand":
            panels["operator"][0].append(f"{entity}/**")
    return panels


def _plots(reports: list[EpisodeReport]) -> list[rrb.View]:
    """The panels that have something to show, in :data:`PANELS` order, the episodes' series together."""
    per_report = [_panels(r) for r in reports]
    views: list[rrb.View] = []
    for name in PANELS:
        shown = [e for panels in per_report for e in panels[name][0]]
        left_out = [e for panels in per_report for e in panels[name][1]]
        if not shown:
            continue
        contents = [f"+ {e}" for e in shown] + [f"- {e}" for e in left_out]
        if name == "skills":
            views.append(rrb.StateTimelineView(origin="/", contents=contents, name=name))
            continue
        defaults = []
        if name == "predicates":  # true or false: a step, never a ramp between samples
            defaults = [rr.SeriesLines.from_fields(interpolation_mode=rr.components.InterpolationMode.StepAfter)]
        views.append(rrb.TimeSeriesView(origin="/", contents=contents, name=name, defaults=defaults))
    return views


def _texts(reports: list[EpisodeReport]) -> list[rrb.View]:
    """The episode's description and, when there are any, its text records (outcome, log lines, skill labels)."""
    documents = [f"{r.base}/episode" for r in reports if any(t.type_name == DESCRIPTION for t in r.topics)]
    logs = []
    for report in reports:
        for t in report.topics:
            if t.type_name == "foxglove.Log":  # a TextLog already, from rerun's importer
                logs.append(report.base + topic_entity(t.topic))
            elif t.type_name == "roboreel.EpisodeOutcome" and t.shown:
                logs.append(f"{report.base}/{t.plots}/**")
            elif t.type_name == "roboreel.SkillSegment" and t.shown:
                logs.append(f"{report.base}/{t.plots}/labels")
    views: list[rrb.View] = []
    if documents:
        views.append(rrb.TextDocumentView(origin="/", contents=[f"+ {d}" for d in documents], name="episode"))
    if logs:
        views.append(rrb.TextLogView(origin="/", contents=[f"+ {e}" for e in logs], name="log"))
    return views


def default_blueprint(reports: list[EpisodeReport], workspace: Workspace | None = None) -> rrb.Blueprint:
    """The layout of ``reports``; the 3D eye frames ``workspace`` (by default, read from the episodes)."""
    if workspace is None:
        for report in reports:
            found = Workspace.from_episode(report)
            workspace = found.merged(workspace) if found is not None else workspace
    rows = [row for r in reports for row in _camera_rows(r)]
    scene = rrb.Spatial3DView(
        origin="/",
        contents=["+ /**", *(f"- {r.base}/plots/**" for r in reports)],
        name="scene",
        spatial_information=rrb.archetypes.SpatialInformation(target_frame=WORLD_FRAME),
        eye_controls=workspace.eye() if workspace is not None and workspace.known else None,
    )
    texts = _texts(reports)
    plots = _plots(reports)
    # Each column with its share of the width: the scene, the one view of everything, gets the most.
    columns: list[tuple[rrb.Container | rrb.View, float]] = []
    if rows:
        cameras_view = rrb.Vertical(*rows, name="cameras") if len(rows) <= 4 else rrb.Tabs(*rows, name="cameras")
        columns.append((cameras_view, 2))
    columns.append((rrb.Vertical(scene, rrb.Tabs(*texts), row_shares=[4, 1]) if texts else scene, 3))
    if plots:
        columns.append((rrb.Vertical(*plots, name="plots"), 2))
    layout = rrb.Horizontal(*(c for c, _ in columns), column_shares=[share for _, share in columns])
    return rrb.Blueprint(layout, collapse_panels=False)
