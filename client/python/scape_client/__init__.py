"""scape_client: a Python client of the scaped fitting daemon (scape.v1.ScapeFitter).

    from scape_client import Client, FitOptions, SearchOptions
    with Client("127.0.0.1:50051", token_file="token.txt") as c:
        info = c.model_info()
        fit = c.fit("capture/", FitOptions(cold=SearchOptions(particles=200), seed=1))
        for r in fit.results:
            print(r.index, r.precision, r.recall, r.params.transl)

Needs Debian's python3-grpcio, python3-protobuf, python3-numpy and python3-pil (Pillow, for
PNGs), and the stubs generated at build time (scape_client/_stubs.py says where they are looked
for).
"""

from .capture import Camera, Capture, CaptureFrame, Frame, Rig, load_capture
from .client import Client, CloseResult, Session
from .errors import InputError, RpcError, ScapeError
from .options import FitOptions, SearchOptions
from .results import (
    BodyParams,
    DofInfo,
    FitResult,
    FrameError,
    FrameResult,
    Job,
    JobProgress,
    JobState,
    JobUpdate,
    JointInfo,
    Limits,
    ModelInfo,
    SequenceShape,
    Silhouette,
    ViewScore,
)

__version__ = "0.1.0"

__all__ = [
    "BodyParams",
    "Camera",
    "Capture",
    "CaptureFrame",
    "Client",
    "CloseResult",
    "DofInfo",
    "FitOptions",
    "FitResult",
    "Frame",
    "FrameError",
    "FrameResult",
    "InputError",
    "Job",
    "JobProgress",
    "JobState",
    "JobUpdate",
    "JointInfo",
    "Limits",
    "ModelInfo",
    "Rig",
    "RpcError",
    "ScapeError",
    "SearchOptions",
    "SequenceShape",
    "Session",
    "Silhouette",
    "ViewScore",
    "load_capture",
]
