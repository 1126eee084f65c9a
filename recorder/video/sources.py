"""Where RGB-D video comes from, without a simulator: a folder of frames and a RealSense camera.

The source vocabulary (``VideoSource``, ``SourceInfo``, ``VideoFrame``, ``Intrinsics``,
``Attachment``, ``VideoSourceError``) lives in ``roboreel.schemas.video``, shared with the
simulated demonstrator (``video_demo`` in the control package), which this package may
not import (ARCHITECTURE.md section 1): ``reel record-video`` opens ``sim:TASK`` itself and hands
every other source name to ``open_source`` here.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from roboreel.schemas.builders import depth_to_mm
from roboreel.schemas.video import Attachment, Intrinsics, SourceInfo, VideoFrame, VideoSource, VideoSourceError

#: 16UC1 depth units per metre.
MM_PER_M = 1000.0
RGB_SUFFIXES = (".jpg", ".jpeg", ".png")
DEPTH_SUFFIXES = (".png", ".npy", ".exr")
#: Intrinsics files a folder may carry, in the order they are looked for; ``metadata`` is Record3D's name in .r3d.
INTRINSICS_FILES = ("intrinsics.json", "metadata.json", "metadata")
#: ARKit (Record3D) cameras look along -z with +y up; OpenCV's look along +z with +y down.
_ARKIT_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


# --- a folder of frames --------------------------------------------------------------------


def _frame_key(path: Path) -> tuple[int, int | str]:
    """Numeric stems sort as numbers (Record3D writes 0.jpg ... 10.jpg), others by name."""
    return (0, int(path.stem)) if path.stem.isdigit() else (1, path.stem)


def _frame_files(directory: Path, suffixes: tuple[str, ...], what: str) -> list[Path]:
    if not directory.is_dir():
        raise VideoSourceError(
            f"{directory} is missing: a video folder holds {what} frames there as 000000{suffixes[0]}, 000001..."
        )
    files = sorted((p for p in directory.iterdir() if p.suffix.lower() in suffixes), key=_frame_key)
    if not files:
        raise VideoSourceError(f"{directory} holds no {what} frames (looked for {', '.join(suffixes)} files)")
    return files


def _pair_frames(rgb: list[Path], depth: list[Path]) -> list[tuple[Path, Path]]:
    """rgb/N.* with depth/N.*: a frame missing on either side would shift every later pair, so it is an error."""
    if len(rgb) == len(depth) and all(r.stem == d.stem for r, d in zip(rgb, depth, strict=True)):
        return list(zip(rgb, depth, strict=True))
    rgb_stems, depth_stems = {p.stem for p in rgb}, {p.stem for p in depth}
    lonely = [p for p in rgb if p.stem not in depth_stems] + [p for p in depth if p.stem not in rgb_stems]
    example = f"; e.g. {lonely[0]} has no counterpart" if lonely else ""
    raise VideoSourceError(
        f"{rgb[0].parent} has {len(rgb)} frames but {depth[0].parent} has {len(depth)}{example}: "
        "every rgb/N frame needs a depth/N frame with the same number; remove or re-export the unpaired ones"
    )


def _camera_matrix(values: Any, path: Path) -> np.ndarray:
    """A 3x3 K from nested rows, or 9 numbers in row-major or column-major order (Record3D's is column-major).

    The order is read from where the principal point sits: row-major puts cx, cy at
    indices 2 and 5, column-major at 6 and 7; the other pair must then be zero.
    """
    k = np.asarray(values, dtype=float)
    if k.shape == (3, 3):
        return k
    if k.shape != (9,):
        raise VideoSourceError(f"{path}: K must be 9 numbers or 3 rows of 3, not {k.tolist()}")
    row_major, column_major = bool(k[[2, 5]].any()), bool(k[[6, 7]].any())
    if row_major == column_major or k[8] != 1:
        raise VideoSourceError(
            f"{path}: cannot tell whether K {k.tolist()} is row- or column-major; write fx, fy, cx, cy instead"
        )
    return k.reshape(3, 3) if row_major else k.reshape(3, 3).T


@dataclass(frozen=True)
class _Calibration:
    k: np.ndarray
    width: int | None
    height: int | None
    fps: float | None
    poses: list[np.ndarray] | None  # camera-to-world, OpenCV axes
    path: Path


def _pose_from_record3d(values: list[float]) -> np.ndarray:
    """Record3D's [qx, qy, qz, qw, tx, ty, tz] (ARKit camera axes) as a 4x4 OpenCV camera-to-world pose."""
    x, y, z, w, *t = np.asarray(values, dtype=float)
    x, y, z, w = np.array([x, y, z, w]) / np.linalg.norm([x, y, z, w])
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    pose = np.eye(4)
    pose[:3, :3] = rot @ _ARKIT_TO_OPENCV
    pose[:3, 3] = t
    return pose


def _read_calibration(folder: Path) -> _Calibration:
    """Intrinsics, image size, fps and (Record3D) camera poses from the folder's intrinsics file."""
    path = next((folder / name for name in INTRINSICS_FILES if (folder / name).is_file()), None)
    if path is None:
        raise VideoSourceError(
            f"{folder} has no intrinsics: add intrinsics.json with "
            '{"fx": ..., "fy": ..., "cx": ..., "cy": ..., "width": ..., "height": ..., "fps": ...} '
            "(or keep Record3D's metadata.json next to rgb/ and depth/)"
        )
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise VideoSourceError(f"{path} is not readable JSON ({exc}); fix or re-export it") from exc
    if not isinstance(data, dict):
        raise VideoSourceError(f"{path} must hold a JSON object with fx, fy, cx, cy (or K), width, height, fps")
    if not any(key in data for key in ("fx", "K")):
        keys = ", ".join(sorted(data)) or "nothing"
        raise VideoSourceError(f"{path} has neither fx, fy, cx, cy nor K; it has: {keys}")
    try:
        if "K" in data and "fx" not in data:
            k = _camera_matrix(data["K"], path)
        else:
            k = np.array([[data["fx"], 0, data["cx"]], [0, data["fy"], data["cy"]], [0, 0, 1]], dtype=float)
        width, height = data.get("width", data.get("w")), data.get("height", data.get("h"))
        poses = data.get("poses")
        return _Calibration(
            k=k,
            width=int(width) if width is not None else None,
            height=int(height) if height is not None else None,
            fps=float(data["fps"]) if data.get("fps") else None,
            poses=[_pose_from_record3d(p) for p in poses] if isinstance(poses, list) and poses else None,
            path=path,
        )
    except VideoSourceError:
        raise
    except KeyError as exc:
        raise VideoSourceError(f"{path} gives fx but not {exc}: give all of fx, fy, cx, cy") from None
    except (TypeError, ValueError) as exc:
        raise VideoSourceError(f"{path} holds a value that is not a number where one belongs ({exc})") from exc


def _read_rgb(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise VideoSourceError(f"cannot read {path}: OpenCV cannot decode it; re-export the frame or remove it")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _read_depth_mm(path: Path) -> np.ndarray:
    """16-bit PNG (millimetres), .npy (float metres, or uint16 millimetres) or .exr (float metres)."""
    if path.suffix.lower() == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise VideoSourceError(f"cannot read {path} as a NumPy array ({exc}); re-export it") from exc
        if depth.ndim != 2:
            raise VideoSourceError(f"{path} has shape {depth.shape}; a depth frame is one (H, W) array")
        if depth.dtype == np.uint16:
            return depth
        if not np.issubdtype(depth.dtype, np.floating):
            raise VideoSourceError(f"{path} holds {depth.dtype}; depth arrays are float metres or uint16 millimetres")
        return depth_to_mm(depth)
    depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if depth is None:
        hint = (
            "this OpenCV reads no OpenEXR: convert the depth to 16-bit PNG (millimetres) or .npy (metres)"
            if path.suffix.lower() == ".exr"
            else "re-export the frame or remove it with its rgb frame"
        )
        raise VideoSourceError(f"cannot read {path}: {hint}")
    if depth.ndim == 3:  # EXR depth maps may come as 3 equal channels
        depth = depth[..., 0]
    if np.issubdtype(depth.dtype, np.floating):
        return depth_to_mm(depth)
    if depth.dtype != np.uint16:
        bits = depth.dtype.itemsize * 8
        raise VideoSourceError(f"{path} is a {bits}-bit {depth.dtype} image; depth PNGs must be 16-bit millimetres")
    return depth


class FolderSource:
    """Frames exported by a phone app or another recorder: ``rgb/N.jpg|png`` + ``depth/N.png|npy|exr`` + intrinsics.

    Layout (Record3D's "EXR + JPG sequence" export has this shape)::

        take/
          intrinsics.json   {"fx", "fy", "cx", "cy", "width", "height", "fps"}, or
          metadata.json     Record3D: "K" (9 numbers, column-major), "w", "h", "fps", "poses"
          rgb/000000.jpg    (or .png; any numbering, sorted numerically)
          depth/000000.png  16-bit millimetres (or .npy float metres, or .exr float metres)

    K describes the RGB image (Record3D's w x h). Depth recorded at a lower resolution
    (Record3D's LiDAR depth is a few hundred pixels across, its "dw" x "dh") is upsampled
    to the RGB size by nearest neighbour, so depth pixel (u, v) is RGB pixel (u, v) and one
    K serves both, without inventing depth values between samples. Record3D's per-frame
    poses become the camera's pose (``tf``). Frame times are the recording's start plus
    N / fps. Everything cheap (the layout, the intrinsics, the first frame's formats) is
    checked at construction, so a bad folder fails before an episode is opened; an
    unreadable frame found later ends the episode as a failure after the frames before
    it are written.
    """

    def __init__(
        self, folder: str | Path, *, fps: float | None = None, camera: str = "phone", prefix: str = "video"
    ) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise VideoSourceError(
                f"{self.folder} is not a folder: give the export folder that holds rgb/, depth/ and intrinsics.json"
            )
        rgb = _frame_files(self.folder / "rgb", RGB_SUFFIXES, "RGB")
        depth = _frame_files(self.folder / "depth", DEPTH_SUFFIXES, "depth")
        self._pairs = _pair_frames(rgb, depth)
        calib = _read_calibration(self.folder)
        height, width = _read_rgb(rgb[0]).shape[:2]
        _read_depth_mm(depth[0])  # a wrong depth format is wrong in every frame: say so before recording
        described = (calib.width or width, calib.height or height)  # a size left out is the frames' own
        if described != (width, height):
            raise VideoSourceError(
                f"{calib.path} describes {described[0]}x{described[1]} images but {rgb[0]} is {width}x{height}; "
                "give the intrinsics of the RGB frames"
            )
        rate = fps or calib.fps
        if not rate or rate <= 0:
            raise VideoSourceError(f'{calib.path} gives no fps: add "fps" to it or pass --fps')
        if calib.poses is not None and len(calib.poses) != len(self._pairs):
            raise VideoSourceError(
                f"{calib.path} has {len(calib.poses)} poses for {len(self._pairs)} frames; re-export the take"
            )
        self._poses = calib.poses
        self.info = SourceInfo(
            description=f"folder:{self.folder}",
            camera=camera,
            intrinsics=Intrinsics.from_matrix(calib.k, width, height),
            fps=float(rate),
            prefix=prefix,
            frame_count=len(self._pairs),
            attachments=(Attachment(calib.path.name, calib.path.read_bytes(), "application/json"),),
            extra={"video_folder": str(self.folder.resolve())},
        )

    def frames(self) -> Iterator[VideoFrame]:
        start = time.time_ns()
        width, height = self.info.intrinsics.width, self.info.intrinsics.height
        for i, (rgb_path, depth_path) in enumerate(self._pairs):
            rgb = _read_rgb(rgb_path)
            if rgb.shape[:2] != (height, width):
                raise VideoSourceError(f"{rgb_path} is {rgb.shape[1]}x{rgb.shape[0]}, the take is {width}x{height}")
            depth = _read_depth_mm(depth_path)
            if depth.shape != (height, width):
                depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
            pose = self._poses[i] if self._poses is not None else None
            yield VideoFrame(start + round(i * 1e9 / self.info.fps), rgb, depth, camera_pose=pose)

    def close(self) -> None:
        """Nothing is held open between frames."""


# --- an Intel RealSense --------------------------------------------------------------------


def _import_realsense() -> Any:
    try:
        import pyrealsense2
    except ImportError as exc:
        raise VideoSourceError(
            "the realsense source needs Intel's Python bindings: pip install pyrealsense2 (and a connected camera)"
        ) from exc
    return pyrealsense2


class RealSenseSource:
    """A RealSense RGB-D camera through ``pyrealsense2``: colour, depth aligned to colour, colour intrinsics.

    Depth is aligned to the colour stream by librealsense (``rs.align``), so the colour
    intrinsics describe both images. The device's depth unit (``depth_scale`` metres, 1 mm
    on D400 cameras) is converted to millimetres; with a 1 mm unit that is the identity.
    Frame times are the device's when it reports them on the host clock (global time),
    else the host's receive time.
    """

    def __init__(
        self,
        serial: str | None = None,
        *,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        camera: str = "realsense",
        prefix: str = "video",
        timeout_ms: int = 5000,
    ) -> None:
        rs = self._rs = _import_realsense()
        self._timeout_ms = timeout_ms
        config = rs.config()
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, int(fps))
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, int(fps))
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            who = f"RealSense {serial}" if serial else "a RealSense"
            raise VideoSourceError(
                f"cannot start {who} at {width}x{height} {fps:g} fps ({exc}); check the cable and the serial "
                "(rs-enumerate-devices lists both)"
            ) from exc
        device = profile.get_device()
        self._mm_per_unit = device.first_depth_sensor().get_depth_scale() * MM_PER_M
        self._align = rs.align(rs.stream.color)
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        model = str(intr.model).rsplit(".", 1)[-1]
        self.info = SourceInfo(
            description=f"realsense:{serial}" if serial else "realsense",
            camera=camera,
            intrinsics=Intrinsics(
                intr.fx,
                intr.fy,
                intr.ppx,
                intr.ppy,
                intr.width,
                intr.height,
                # Brown-Conrady's k1, k2, p1, p2, k3 are plumb_bob's D; other models keep librealsense's name.
                "plumb_bob" if model in ("brown_conrady", "none") else model,
                tuple(float(c) for c in intr.coeffs),
            ),
            fps=float(fps),
            prefix=prefix,
            live=True,
            extra={
                "realsense_serial": device.get_info(rs.camera_info.serial_number),
                "realsense_name": device.get_info(rs.camera_info.name),
                "depth_scale_m": repr(self._mm_per_unit / MM_PER_M),
            },
        )

    def frames(self) -> Iterator[VideoFrame]:
        """Frames until the capture stops asking (``max_frames``, Ctrl-C)."""
        rs = self._rs
        while True:
            try:
                frameset = self._pipeline.wait_for_frames(self._timeout_ms)
            except RuntimeError as exc:
                raise VideoSourceError(f"the RealSense sent no frames for {self._timeout_ms} ms ({exc})") from exc
            aligned = self._align.process(frameset)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if not color or not depth:
                continue  # alignment drops a frame now and then while streams start
            raw = np.asanyarray(depth.get_data())
            exact = np.isclose(self._mm_per_unit, 1.0, rtol=1e-6)  # D400: 1 mm units (as float32, 1.00000005)
            depth_mm = raw.copy() if exact else depth_to_mm(raw * (self._mm_per_unit / MM_PER_M))
            on_host_clock = color.get_frame_timestamp_domain() == rs.timestamp_domain.global_time
            stamp = round(color.get_timestamp() * 1e6) if on_host_clock else time.time_ns()
            yield VideoFrame(stamp, np.asanyarray(color.get_data()).copy(), depth_mm)

    def close(self) -> None:
        self._pipeline.stop()


# --- naming a source -----------------------------------------------------------------------

#: The sources ``open_source`` opens; ``reel record-video`` opens ``sim:TASK`` itself (it needs the control package).
SOURCE_KINDS = ("folder", "realsense")
SOURCE_FORMS = "folder:PATH | realsense[:SERIAL]"


def open_source(text: str, *, fps: float | None = None) -> VideoSource:
    """The source ``text`` names: ``folder:PATH`` or ``realsense[:SERIAL]``.

    A folder gives all of its frames, a camera streams until stopped (``record_video``'s
    ``max_frames`` cuts either short). ``fps`` overrides the folder's rate; a RealSense
    runs at 30 fps unless given.
    """
    kind, _, rest = text.partition(":")
    if kind == "folder":
        if not rest:
            raise VideoSourceError(f"{text!r}: give the folder, e.g. folder:./take1")
        return FolderSource(Path(rest).expanduser(), fps=fps)
    if kind == "realsense":
        return RealSenseSource(rest or None, fps=fps or 30.0)
    raise VideoSourceError(f"unknown video source {text!r}; use {SOURCE_FORMS}")
