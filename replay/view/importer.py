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
``DepthImage`` (the bytes are not touched) and its scale is logged once.

And a ``FrameTransforms`` topic (``<robot>/tf``: the base and every camera, all stamped alike)
is imported as one entity holding several transforms at each time, of which a latest-at query
sees one: rerun's viewer placed the eye-in-hand camera with another frame's pose, a metre
off, and the dataframe API reads back one camera of the several. Its rows are split into one
entity per child frame (``/panda/tf/eye_in_hand``), each with one transform per time.
"""

from __future__ import annotations

import threading
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
from rerun.chunk import Chunk, McapReader

from ..episode_reader import EpisodeReadError
from ..salvage import Segment

#: Meters per unit of a depth pixel, by the rerun channel datatype the importer gives it.
DEPTH_METERS = {rr.ChannelDatatype.U16.value: 1000.0, rr.ChannelDatatype.F32.value: 1.0}
_DEPTH = "rerun.archetypes.DepthImage"
_CHILD_FRAME = "Transform3D:child_frame"


def topic_entity(topic: str) -> str:
    """The entity path rerun's importer gives a topic (``panda/joint_states`` -> ``/panda/joint_states``)."""
    return "/" + "/".join(rr.escape_entity_path_part(part) for part in topic.split("/") if part)


def depth_meter(batch: pa.RecordBatch) -> float | None:
    """Meters per unit when a chunk's ``batch`` holds depth frames (single channel, no colour model), else None."""
    if "Image:format" not in batch.schema.names or "Image:buffer" not in batch.schema.names:
        return None
    formats = batch.column("Image:format").flatten()
    if not len(formats) or formats.field("color_model").null_count != len(formats):
        return None
    datatypes = set(formats.field("channel_datatype").to_pylist())
    return DEPTH_METERS.get(datatypes.pop()) if len(datatypes) == 1 else None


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


def as_depth(batch: pa.RecordBatch) -> Chunk:
    """A chunk's ``batch`` as a new chunk, its Image buffer and format relabelled as a DepthImage's (fresh ids)."""
    fields, columns = [], []
    for f, column in zip(batch.schema, batch.columns, strict=True):
        if f.name == "rerun.controls.RowId":
            continue
        if f.name in ("Image:buffer", "Image:format"):
            meta = dict(f.metadata)
            name = f.name.replace("Image:", "DepthImage:")
            meta |= {b"rerun:archetype": _DEPTH.encode(), b"rerun:component": name.encode()}
            f = pa.field(name, f.type, f.nullable, meta)
        fields.append(f)
        columns.append(column)
    meta = {k: v for k, v in batch.schema.metadata.items() if k != b"rerun:id"}
    (depth,) = Chunk.from_record_batch(pa.RecordBatch.from_arrays(columns, schema=pa.schema(fields, meta)))
    return depth


class Importer:
    """One MCAP file into ``rec`` under ``prefix`` on a thread of its own; the chunks of ``ours`` (topic names)
    are also kept for the caller."""

    def __init__(
        self, rec: rr.RecordingStream, path: Path, prefix: str, ours: list[str], segments: list[Segment] | None = None
    ) -> None:
        self.rec, self.path, self.prefix = rec, path, prefix
        self._ours = {topic_entity(t): t for t in ours}
        self._chunks: dict[str, list[Chunk]] = {topic: [] for topic in ours}
        self.depth: dict[str, float] = {}  # entity (without prefix) -> meters per unit, of the depth topics seen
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
        """Wait for the import to end and log what it found; our topics' chunks, by topic."""
        self.join()
        if self._error is not None:
            raise EpisodeReadError(
                f"{self.path}: rerun's MCAP importer cannot read it ({self._error}); check it with `reel log check`"
            ) from self._error
        for entity, meter in self.depth.items():
            self.rec.log(self.prefix + entity, rr.DepthImage.from_fields(meter=meter, colormap="turbo"), static=True)
        return self._chunks

    def _send(self) -> None:
        try:
            for segment in self.segments:
                if not segment.intact():  # rerun's importer may stop at, or loop on, a damaged chunk: not read
                    self.stopped = segment
                    return
                reader = McapReader(self.path, start_time_ns=segment.start_ns, end_time_ns=segment.end_ns)
                rr.send_chunks(reader.stream().flat_map(self._convert), recording=self.rec)
        except BaseException as error:  # raised again on the caller's thread by wait()
            self._error = error

    def _convert(self, chunk: Chunk) -> list[Chunk]:
        """Called by the importer for every chunk, in file order."""
        topic = self._ours.get(chunk.entity_path)
        chunks = [chunk]
        if topic is not None:
            self._chunks[topic].append(chunk)
        elif not chunk.is_static:
            batch = chunk.to_record_batch()
            meter = depth_meter(batch)
            if meter is not None:
                self.depth.setdefault(chunk.entity_path, meter)
                chunks = [as_depth(batch)]
            else:
                chunks = per_child_frame(chunk, batch)
        return [c.with_entity_path(self.prefix + c.entity_path) for c in chunks] if self.prefix else chunks
