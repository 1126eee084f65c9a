"""rerun's own MCAP importer, run in-process on a thread of its own, with our topics handed back to us.

``rerun.chunk.McapReader`` is the importer behind ``rerun mcap convert`` and
``rr.log_file_from_path``: it turns Foxglove-typed topics into rerun archetypes and decodes
every other protobuf topic into Arrow structs, natively. It runs on a thread of its own (the
caller logs the robot model meanwhile) and keeps, as they go by, the chunks of the topics
we draw more of (joint states, actions, poses, ...), whose columns the view then reads. All
it reads reaches the recording, so what the importer alone would show is all there.

On the way, depth frames become metric depth: a ``RawImage`` holding single-channel 16-bit
(millimetres, ``16UC1``) or 32-bit float (metres, ``32FC1``) pixels is imported as an
``Image``, which rerun cannot show in metres or back-project; its columns are relabelled as a
``DepthImage`` by a lens, natively as they stream by (the bytes are not touched, nor seen by
Python), and its scale is logged once. A topic's first frame says whether it is depth.

And a ``FrameTransforms`` topic (``<robot>/tf``: the base and every camera, all stamped alike)
is imported as one entity holding several transforms at each time, of which a latest-at query
sees one: rerun's viewer placed the eye-in-hand camera with another frame's pose, a metre
off, and the dataframe API reads back one camera of the several. Its rows are split into one
entity per child frame (``/panda/tf/eye_in_hand``), each with one transform per time.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
from rerun.chunk import Chunk, DeriveLens, LazyChunkStream, McapReader, Selector

from ..episode_reader import EpisodeReader, EpisodeReadError, TopicInfo
from ..salvage import Segment

#: Meters per unit of a depth pixel, by the RawImage encodings rerun's importer gives no colour model.
DEPTH_ENCODINGS = {"16UC1": 1000.0, "32FC1": 1.0}
_CHILD_FRAME = "Transform3D:child_frame"
#: A depth topic's Image columns relabelled as a DepthImage's (the chunk's other columns kept).
_AS_DEPTH = [
    DeriveLens("Image:buffer").to_component(rr.DepthImage.descriptor_buffer(), Selector(".")),
    DeriveLens("Image:format").to_component(rr.DepthImage.descriptor_format(), Selector(".")),
]


def topic_entity(topic: str) -> str:
    """The entity path rerun's importer gives a topic (``panda/joint_states`` -> ``/panda/joint_states``)."""
    return "/" + "/".join(rr.escape_entity_path_part(part) for part in topic.split("/") if part)


def per_child_frame(chunk: Chunk, batch: pa.RecordBatch) -> list[Chunk]:
    """A temporal chunk of transforms to several child frames as one chunk per child frame, each on the entity
    ``<entity>/<child frame>`` (the same rows and row ids, so nothing is duplicated); other chunks as they are."""
    if _CHILD_FRAME not in batch.schema.names:
        return [chunk]
    children = pc.list_element(batch.column(_CHILD_FRAME), 0)
    names = pc.unique(children).to_pylist()
    meta = {k: v for k, v in batch.schema.metadata.items() if k != b"rerun:id"}
    out = []
    for name in names:
        rows = batch.filter(pc.equal(children, name)).replace_schema_metadata(meta)
        (part,) = Chunk.from_record_batch(rows)
        out.append(part.with_entity_path(f"{chunk.entity_path}/{rr.escape_entity_path_part(name)}"))
    return out


@dataclass(frozen=True)
class ImportPlan:
    """What the import does beyond rerun's own, topic by topic; only the chunks of ``kept`` and ``transforms``
    pass through Python, the others go from rerun's reader to the recording natively."""

    kept: list[str]  # topics whose chunks are handed back to the caller
    depth: dict[str, float] = field(default_factory=dict)  # depth topics -> meters per unit: shown as DepthImage
    transforms: list[str] = field(default_factory=list)  # FrameTransforms topics: one entity per child frame

    @classmethod
    def of(cls, reader: EpisodeReader, kept: list[str]) -> ImportPlan:
        """The plan for the file ``reader`` reads, from its topic table and each raw image topic's first frame."""
        depth, transforms = {}, []
        for info in reader.topics():
            if info.type_name == "foxglove.FrameTransforms":
                transforms.append(info.topic)
            elif info.type_name == "foxglove.RawImage" and info.decodable and info.count:
                meter = _depth_meter(reader, info)
                if meter is not None:
                    depth[info.topic] = meter
        return cls(kept, depth, transforms)


def _depth_meter(reader: EpisodeReader, info: TopicInfo) -> float | None:
    """Meters per unit of ``info``'s frames when its first one is depth; None when it is not (or unreadable: then
    the damage is named by the import, and the frames are shown as rerun's importer shows them)."""
    try:
        first = reader.latest_at(info.topic, info.start_ns)
    except EpisodeReadError:
        return None
    return DEPTH_ENCODINGS.get(first.message.encoding) if first is not None else None


class Importer:
    """One MCAP file into ``rec`` under ``prefix`` on a thread of its own, as ``plan`` says; the chunks of the
    plan's kept topics are also kept for the caller."""

    def __init__(
        self, rec: rr.RecordingStream, path: Path, prefix: str, plan: ImportPlan, segments: list[Segment] | None = None
    ) -> None:
        self.rec, self.path, self.prefix, self.plan = rec, path, prefix, plan
        self._kept = {topic_entity(t): t for t in plan.kept}
        self._chunks: dict[str, list[Chunk]] = {topic: [] for topic in plan.kept}
        # the stretches of log time to import, in order, each once its chunks are checked (salvage.IndexCheck)
        self.segments = segments or [Segment()]
        self.stopped: Segment | None = None  # the first stretch not imported: a chunk of it failed its check
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._send, name=f"import {self.path.name}", daemon=True)
        self._thread.start()

    def join(self) -> None:
        """Wait for the import to end."""
        assert self._thread is not None, "start() first"
        self._thread.join()

    def wait(self) -> dict[str, list[Chunk]]:
        """Wait for the import to end and log what it found; the kept topics' chunks, by topic."""
        self.join()
        if self._error is not None:
            raise EpisodeReadError(
                f"{self.path}: rerun's MCAP importer cannot read it ({self._error}); check it with `reel log check`"
            ) from self._error
        return self._chunks

    def _send(self) -> None:
        try:
            for topic, meter in self.plan.depth.items():
                depth = rr.DepthImage.from_fields(meter=meter, colormap="turbo")
                self.rec.log(self.prefix + topic_entity(topic), depth, static=True)
            pending = list(self.segments)
            while pending:
                first = pending.pop(0)
                if not first.intact():  # rerun's importer may stop at, or loop on, a damaged chunk: not read
                    self.stopped = first
                    return
                end = first.end_ns
                while pending and pending[0].checked():  # checked already: read with this one, each chunk once
                    end = pending.pop(0).end_ns
                reader = McapReader(self.path, start_time_ns=first.start_ns, end_time_ns=end)
                rr.send_chunks(self._converted(reader.stream()), recording=self.rec)
        except BaseException as error:  # raised again on the caller's thread by wait()
            self._error = error

    def _converted(self, stream: LazyChunkStream) -> LazyChunkStream:
        """``stream`` with depth relabelled (natively), the kept topics kept and the transforms split; the chunks of
        every other topic pass on without Python seeing them (unless a prefix moves them all)."""
        depth = [topic_entity(t) for t in self.plan.depth]
        if depth:
            stream = stream.lenses(_AS_DEPTH, output_mode="forward_unmatched", content=depth)
        looked_at = [*self._kept, *map(topic_entity, self.plan.transforms)]
        if self.prefix or not looked_at:
            return stream.flat_map(self._convert)
        python, native = stream.split(content=looked_at)
        return LazyChunkStream.merge(python.flat_map(self._convert), native)

    def _convert(self, chunk: Chunk) -> list[Chunk]:
        """Called by the importer for the chunks it passes through Python, in file order."""
        topic = self._kept.get(chunk.entity_path)
        chunks = [chunk]
        if topic is not None:
            self._chunks[topic].append(chunk)
        elif not chunk.is_static:
            chunks = per_child_frame(chunk, chunk.to_record_batch())
        return [c.with_entity_path(self.prefix + c.entity_path) for c in chunks] if self.prefix else chunks
