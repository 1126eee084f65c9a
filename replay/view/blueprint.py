"""The default layout: camera panels, the 3D scene, and the time series, built from what was logged."""

from __future__ import annotations

import rerun.blueprint as rrb

from .scene import WORLD_FRAME
from .viewer import EpisodeReport

CAMERA_STREAMS = ("rgb/compressed", "rgb", "depth", "segmentation")


def _cameras(report: EpisodeReport) -> list[rrb.Spatial2DView]:
    """One panel per camera stream: colour, metric depth, segmentation (``<robot>/cameras/<name>/<stream>``)."""
    views = []
    for topic in sorted({t.topic for t in report.topics}):
        parts = topic.split("/")
        stream = "/".join(parts[3:])
        if len(parts) >= 4 and parts[1] == "cameras" and stream in CAMERA_STREAMS:
            views.append(rrb.Spatial2DView(origin=f"{report.base}/{topic}", name=f"{parts[2]} {stream}"))
    return views


def _plots(report: EpisodeReport) -> list[rrb.TimeSeriesView]:
    plotted = [t for t in report.topics if any(s.startswith(("series", "outcome", "skill")) for s in t.shown)]
    views = []
    for t in plotted:
        views.append(rrb.TimeSeriesView(origin=f"{report.base}/plots/{t.topic}", name=t.topic))
    return views


def default_blueprint(reports: list[EpisodeReport]) -> rrb.Blueprint:
    cameras = [v for r in reports for v in _cameras(r)]
    plots = [v for r in reports for v in _plots(r)]
    scene = rrb.Spatial3DView(
        origin="/",
        contents=["+ /**", *(f"- {r.base}/plots/**" for r in reports)],
        name="scene",
        spatial_information=rrb.archetypes.SpatialInformation(target_frame=WORLD_FRAME),
    )
    columns: list = []
    if cameras:
        columns.append(rrb.Vertical(*cameras) if len(cameras) <= 4 else rrb.Tabs(*cameras))
    columns.append(scene)
    if plots:
        columns.append(rrb.Tabs(*plots) if len(plots) > 5 else rrb.Vertical(*plots))
    return rrb.Blueprint(rrb.Horizontal(*columns), collapse_panels=False)
