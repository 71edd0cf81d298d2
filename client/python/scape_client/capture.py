"""Rigs, frames and capture folders on the client's side.

A capture folder (core/capture/capture.h, the layout `scape synth` writes and `scape fit` reads):
  rig.json                          the rig (core/camera/rig_io.h's JSON form, below)
  frames/<frame:06d>/<camera>.png   8-bit single-channel masks of the camera's size, non-zero =
                                    foreground; a missing file is a dropped view
  ground_truth.json                 optional (synthetic captures); not read here
rig.json: {"up": [0, 0, 1], "cameras": [{"name": "cam00", "width": 640, "height": 480,
  "K": [9 values, row-major], "dist": [k1 k2 p1 p2 k3] (0, 4 or 5 values),
  "R": [9 values, row-major, cam_from_world], "t": [3 values, metres]}]}

A frame's views are given as numpy arrays (H×W, any integer or bool dtype, non-zero =
foreground), which are encoded as PNG, or as PNG bytes, which are sent as they are after their
header is checked (an 8-bit single-channel PNG of the camera's size). Note that the daemon reads a
PNG's pixel as foreground when it is > 127 (arrays are encoded as 0/255, so any non-zero value
counts).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from typing import Dict, Iterable, Iterator, List, Mapping, Union

import numpy as np

from . import png
from ._stubs import pb
from .errors import InputError

# A view as the caller gives it: an H×W mask array or the bytes of a PNG.
View = Union[np.ndarray, bytes, bytearray, memoryview]

_NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")


@dataclass
class Camera:
    """One calibrated OpenCV pinhole camera: x_cam = R·X_world + t, x_img = K·distort(x_cam/z).

    K: (3, 3) intrinsics, pixels. dist: (0,), (4,) or (5,) k1 k2 p1 p2 [k3]. R: (3, 3) and t: (3,)
    cam_from_world, t in metres. width, height: image size, pixels.
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray

    def to_proto(self, m) -> None:
        m.name = self.name
        m.width = int(self.width)
        m.height = int(self.height)
        m.K[:] = [float(v) for v in np.ravel(self.K)]
        m.dist[:] = [float(v) for v in np.ravel(self.dist)]
        m.R[:] = [float(v) for v in np.ravel(self.R)]
        m.t[:] = [float(v) for v in np.ravel(self.t)]


@dataclass
class Rig:
    """A capture rig: cameras in order and the world's up axis (3,)."""

    cameras: List[Camera]
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    @property
    def camera_names(self) -> List[str]:
        return [c.name for c in self.cameras]

    def camera(self, name: str) -> Camera:
        """The camera of that name; InputError listing the rig's cameras when there is none."""
        for c in self.cameras:
            if c.name == name:
                return c
        raise InputError(f"no camera '{name}' in the rig (cameras: {', '.join(self.camera_names)})")

    def to_proto(self, m=None):
        """Fills (or makes) a scape.v1.Rig."""
        m = m if m is not None else pb.Rig()
        del m.cameras[:]
        for c in self.cameras:
            c.to_proto(m.cameras.add())
        m.up[:] = [float(v) for v in np.ravel(self.up)]
        return m

    @classmethod
    def from_dict(cls, d: Mapping, where: str = "rig") -> "Rig":
        """The rig of rig.json's parsed form; InputError naming the path
        ("rig.json: cameras[2].K: ...")."""
        if not isinstance(d, Mapping):
            raise InputError(f"{where}: a JSON object is needed")
        cams = d.get("cameras")
        if not isinstance(cams, list) or not cams:
            raise InputError(f"{where}: cameras: a non-empty list is needed")
        cameras = []
        for i, c in enumerate(cams):
            p = f"{where}: cameras[{i}]"
            if not isinstance(c, Mapping):
                raise InputError(f"{p}: a JSON object is needed")
            name = c.get("name")
            if not isinstance(name, str) or not _NAME.match(name):
                raise InputError(f"{p}.name: 1..64 characters of [A-Za-z0-9_.-] are needed")

            def numbers(key: str, sizes) -> np.ndarray:
                v = c.get(key, [] if 0 in sizes else None)
                try:
                    a = np.array(v, dtype=np.float64).ravel()
                except (TypeError, ValueError):
                    a = None
                if a is None or a.size not in sizes or not np.all(np.isfinite(a)):
                    raise InputError(
                        f"{p}.{key}: {' or '.join(map(str, sizes))} finite numbers are needed"
                    )
                return a

            def size(key: str) -> int:
                v = c.get(key)
                if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                    raise InputError(f"{p}.{key}: a positive integer (pixels) is needed")
                return v

            cameras.append(
                Camera(
                    name=name,
                    width=size("width"),
                    height=size("height"),
                    K=numbers("K", (9,)).reshape(3, 3),
                    dist=numbers("dist", (0, 4, 5)),
                    R=numbers("R", (9,)).reshape(3, 3),
                    t=numbers("t", (3,)),
                )
            )
        up = np.array([0.0, 0.0, 1.0])
        if "up" in d:
            try:
                up = np.array(d["up"], dtype=np.float64).ravel()
            except (TypeError, ValueError):
                up = np.zeros(0)
            if up.size != 3:
                raise InputError(f"{where}: up: 3 numbers are needed")
        names = [c.name for c in cameras]
        if len(set(names)) != len(names):
            raise InputError(f"{where}: camera names repeat ({', '.join(names)})")
        return cls(cameras, up)

    @classmethod
    def from_json_file(cls, path: str) -> "Rig":
        """Reads a rig.json; InputError naming the file and the bad field."""
        try:
            with open(path, "r", encoding="utf-8") as f:
                d = json.load(f)
        except FileNotFoundError:
            raise InputError(f"{path}: no such rig file") from None
        except (OSError, ValueError) as e:
            raise InputError(f"{path}: not a readable JSON rig ({e})") from None
        return cls.from_dict(d, path)

    def to_dict(self) -> Dict:
        """rig.json's form."""
        return {
            "up": np.ravel(self.up).tolist(),
            "cameras": [
                {
                    "name": c.name,
                    "width": int(c.width),
                    "height": int(c.height),
                    "K": np.ravel(c.K).tolist(),
                    "dist": np.ravel(c.dist).tolist(),
                    "R": np.ravel(c.R).tolist(),
                    "t": np.ravel(c.t).tolist(),
                }
                for c in self.cameras
            ],
        }


@dataclass
class Frame:
    """One frame of silhouettes: camera name -> view (an H×W mask array or PNG bytes).

    index: frame number, strictly increasing within a sequence, 0..2^31-1. timestamp_s: capture
    time, seconds. A camera without a view is a dropped view.
    """

    index: int
    views: Dict[str, View]
    timestamp_s: float = 0.0


# What the fitting calls accept as a sequence's frames: Frame objects, or plain camera -> view
# mappings (numbered 0, 1, 2, ... with timestamps index / fps).
FrameLike = Union[Frame, Mapping[str, View]]


def encode_view(view: View, camera: Camera, where: str) -> bytes:
    """The PNG bytes to send for one view, checked against its camera; InputError naming `where`
    (e.g. `frame 3, camera 'cam02'`) for a wrong shape, dtype or PNG format."""
    if isinstance(view, (bytes, bytearray, memoryview)):
        data = bytes(view)
        try:
            h = png.read_header(data)
        except png.PngError as e:
            raise InputError(f"{where}: {e}") from None
        if not h.is_single_channel_8bit:
            raise InputError(
                f"{where}: PNG is {h.channels}-channel {h.bit_depth}-bit (colour type "
                f"{h.color_type}), an 8-bit single-channel mask is needed"
            )
        if (h.width, h.height) != (camera.width, camera.height):
            raise InputError(
                f"{where}: PNG is {h.width}x{h.height} pixels, camera '{camera.name}' is "
                f"{camera.width}x{camera.height}"
            )
        return data
    a = np.asarray(view)
    if a.dtype.kind not in "biu":
        raise InputError(f"{where}: mask dtype {a.dtype} (an integer or bool H×W array is needed)")
    if a.ndim != 2:
        raise InputError(
            f"{where}: mask of shape {a.shape}, an H×W array is needed (camera '{camera.name}' "
            f"is {camera.height}x{camera.width}, H×W)"
        )
    if a.shape != (camera.height, camera.width):
        raise InputError(
            f"{where}: mask of shape {a.shape[0]}x{a.shape[1]} (H×W), camera '{camera.name}' is "
            f"{camera.height}x{camera.width}"
        )
    return png.encode_mask(a)


def frame_to_proto(frame: Frame, rig: Rig, m=None, check: bool = True):
    """Fills (or makes) a scape.v1.Frame; InputError for an unknown camera, no view, or a bad
    view. With check=False PNG bytes go out unchecked (for testing the daemon's own checks)."""
    m = m if m is not None else pb.Frame()
    m.index = int(frame.index)
    m.timestamp_s = float(frame.timestamp_s)
    if not frame.views:
        raise InputError(f"frame {frame.index}: no views")
    by_name = {c.name: c for c in rig.cameras}
    for name, view in frame.views.items():
        where = f"frame {frame.index}, camera '{name}'"
        camera = by_name.get(name)
        if camera is None:
            raise InputError(
                f"{where}: no such camera in the rig (cameras: {', '.join(by_name)})"
            )
        if not check and isinstance(view, (bytes, bytearray, memoryview)):
            m.views[name] = bytes(view)
        else:
            m.views[name] = encode_view(view, camera, where)
    return m


def as_frames(frames: Iterable[FrameLike], fps: float = 30.0) -> Iterator[Frame]:
    """Frames from Frame objects or camera -> view mappings (numbered from 0, timestamp
    index / fps seconds); InputError for anything else."""
    for i, f in enumerate(frames):
        if isinstance(f, Frame):
            yield f
        elif isinstance(f, Mapping):
            yield Frame(index=i, views=dict(f), timestamp_s=i / fps if fps > 0 else 0.0)
        elif isinstance(f, CaptureFrame):
            yield f.frame()
        else:
            raise InputError(
                f"frame {i}: a Frame or a mapping camera name -> view is needed, got "
                f"{type(f).__name__}"
            )


@dataclass
class CaptureFrame:
    """One frame of a capture folder: its number and the mask file of each camera that has one."""

    index: int
    paths: Dict[str, str]  # camera name -> frames/<index:06d>/<camera>.png
    timestamp_s: float = 0.0

    def frame(self) -> Frame:
        """The frame with its PNG files' bytes (sent as they are)."""
        views = {}
        for name, path in self.paths.items():
            try:
                with open(path, "rb") as f:
                    views[name] = f.read()
            except OSError as e:
                raise InputError(f"{path}: cannot read ({e.strerror})") from None
        return Frame(self.index, views, self.timestamp_s)

    def masks(self) -> Dict[str, np.ndarray]:
        """camera name -> H×W uint8 mask as stored (decoded from the PNG files; a multi-channel
        file gives the mean of its channels)."""
        out = {}
        for name, data in self.frame().views.items():
            try:
                image = png.decode(data)
            except png.PngError as e:
                raise InputError(f"{self.paths[name]}: {e}") from None
            out[name] = image
        return out


@dataclass
class Capture:
    """A capture folder read from disk: its rig and its frames in ascending order."""

    folder: str
    rig: Rig
    frames: List[CaptureFrame]

    def __len__(self) -> int:
        return len(self.frames)

    def iter_frames(self) -> Iterator[Frame]:
        """The frames with their PNG bytes, read one at a time."""
        for f in self.frames:
            yield f.frame()


def load_capture(
    folder: str, first: int = 0, count: int = 0, fps: float = 30.0
) -> Capture:
    """Reads a capture folder's rig and frame listing (the PNGs are read when sent).

    first, count: only frames first..first+count-1 of the listing (count 0: all). fps: frame rate
    of the timestamps (index / fps seconds; 0 = all 0). InputError naming the folder or file when
    it is not a capture: no folder, no rig.json, no frames/ or no frame with a camera's PNG.
    """
    if not os.path.isdir(folder):
        raise InputError(f"{folder}: not a folder (a capture folder holds rig.json and frames/)")
    rig_path = os.path.join(folder, "rig.json")
    if not os.path.isfile(rig_path):
        raise InputError(f"{folder}: no rig.json (a capture folder holds rig.json and frames/)")
    rig = Rig.from_json_file(rig_path)
    frames_dir = os.path.join(folder, "frames")
    if not os.path.isdir(frames_dir):
        raise InputError(f"{frames_dir}: not a folder of frames")
    if first < 0 or count < 0:
        raise InputError("first, count: must be >= 0")
    listing = []
    for name in os.listdir(frames_dir):
        d = os.path.join(frames_dir, name)
        if not (name.isdigit() and len(name) <= 9 and os.path.isdir(d)):
            continue
        paths = {}
        for c in rig.cameras:
            p = os.path.join(d, c.name + ".png")
            if os.path.isfile(p):
                paths[c.name] = p
        if paths:
            index = int(name)
            listing.append(CaptureFrame(index, paths, index / fps if fps > 0 else 0.0))
    listing.sort(key=lambda f: f.index)
    listing = listing[first : first + count] if count > 0 else listing[first:]
    if not listing:
        raise InputError(
            f"{frames_dir}: no frames (folders <frame:06d>/ holding <camera>.png of the rig's "
            f"cameras {', '.join(rig.camera_names)})"
        )
    return Capture(folder, rig, listing)
