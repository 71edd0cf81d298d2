"""What the daemon answers, as dataclasses with numpy arrays (no protobuf in them).

Units follow fitting_service.proto: metres, radians, seconds; points are in the rig's world frame
unless a field says otherwise. Body parameters carry smplx names (betas, body_pose,
global_orient, transl).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from . import png
from ._stubs import pb


def _array(values, dtype=np.float64, columns: Optional[int] = None) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    if columns is not None:
        a = a.reshape(-1, columns)
    return a


@dataclass
class BodyParams:
    """The state of one body.

    betas:         (K,) shape coefficients in standard deviations of each PCA component.
    body_pose:     (D,) joint angles of the non-root joints in ModelInfo.dofs order, radians
                   (empty = all 0).
    global_orient: (3,) root rotation about its rest joint position, axis-angle, radians.
    transl:        (3,) translation of the root joint from its rest position, world metres.
    """

    betas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    body_pose: np.ndarray = field(default_factory=lambda: np.zeros(0))
    global_orient: np.ndarray = field(default_factory=lambda: np.zeros(3))
    transl: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_proto(cls, m) -> "BodyParams":
        return cls(
            betas=_array(m.betas),
            body_pose=_array(m.body_pose),
            global_orient=_array(m.global_orient) if len(m.global_orient) else np.zeros(3),
            transl=_array(m.transl) if len(m.transl) else np.zeros(3),
        )

    def to_proto(self, m=None):
        """Fills (or makes) a scape.v1.BodyParams."""
        m = m if m is not None else pb.BodyParams()
        m.betas[:] = [float(v) for v in np.ravel(self.betas)]
        m.body_pose[:] = [float(v) for v in np.ravel(self.body_pose)]
        m.global_orient[:] = [float(v) for v in np.ravel(self.global_orient)]
        m.transl[:] = [float(v) for v in np.ravel(self.transl)]
        return m

    def as_dict(self) -> Dict[str, list]:
        """The JSON body form scape-client reads ({"betas": [...], "body_pose": [...], ...})."""
        return {
            "betas": np.ravel(self.betas).tolist(),
            "body_pose": np.ravel(self.body_pose).tolist(),
            "global_orient": np.ravel(self.global_orient).tolist(),
            "transl": np.ravel(self.transl).tolist(),
        }


# ------------------------------------------------------------------------------------------------
# Model info.


@dataclass
class JointInfo:
    """A joint of the model's skeleton; joint j moves rigid part j."""

    name: str
    parent: int  # index of the parent joint, -1 for the root
    rest_position: np.ndarray  # (3,) body frame, metres
    frame: np.ndarray  # (3, 3) rest frame, columns are the DOF axes in the body frame


@dataclass
class DofInfo:
    """One entry of body_pose."""

    name: str  # "l_knee.x" style
    min_angle: float  # radians
    max_angle: float  # radians, >= min_angle
    joint: int  # index into ModelInfo.joints
    axis: int  # 0 = x, 1 = y, 2 = z of the joint's rest frame


@dataclass
class Limits:
    """The daemon's bounds on requests (fitting_service.proto, Limits)."""

    max_cameras: int
    max_image_side: int  # pixels
    max_image_bytes: int  # bytes of one PNG
    max_message_bytes: int
    max_frames_per_request: int
    max_fit_threads: int
    max_sessions: int
    max_concurrent_fits: int
    stream_queue_frames: int
    idle_session_timeout_s: float
    max_shape_frames: int


@dataclass
class ModelInfo:
    """The daemon's model and limits.

    template_vertices (V, 3) float64 body-frame metres and template_faces (F, 3) int32 are set only
    when asked for (model_info(include_template=True)); None otherwise.
    """

    model_path: str
    vertices: int  # template vertex count V
    faces: int  # template triangle count F
    betas: int  # shape components
    joints: List[JointInfo]
    dofs: List[DofInfo]
    up: np.ndarray  # (3,) body up axis, unit
    metadata: Dict[str, str]
    limits: Limits
    renderer: str  # "cpu" or "osmesa"
    server_version: str
    template_vertices: Optional[np.ndarray] = None
    template_faces: Optional[np.ndarray] = None

    @property
    def joint_names(self) -> List[str]:
        return [j.name for j in self.joints]

    @property
    def dof_names(self) -> List[str]:
        return [d.name for d in self.dofs]

    @classmethod
    def from_proto(cls, m) -> "ModelInfo":
        limits = Limits(
            max_cameras=m.limits.max_cameras,
            max_image_side=m.limits.max_image_side,
            max_image_bytes=m.limits.max_image_bytes,
            max_message_bytes=m.limits.max_message_bytes,
            max_frames_per_request=m.limits.max_frames_per_request,
            max_fit_threads=m.limits.max_fit_threads,
            max_sessions=m.limits.max_sessions,
            max_concurrent_fits=m.limits.max_concurrent_fits,
            stream_queue_frames=m.limits.stream_queue_frames,
            idle_session_timeout_s=m.limits.idle_session_timeout_s,
            max_shape_frames=m.limits.max_shape_frames,
        )
        joints = [
            JointInfo(
                name=j.name,
                parent=j.parent,
                rest_position=np.array([j.x, j.y, j.z]),
                frame=_array(j.frame, columns=3) if len(j.frame) == 9 else np.eye(3),
            )
            for j in m.joints
        ]
        dofs = [DofInfo(d.name, d.min_angle, d.max_angle, d.joint, d.axis) for d in m.dofs]
        return cls(
            model_path=m.model_path,
            vertices=m.vertices,
            faces=m.faces,
            betas=m.betas,
            joints=joints,
            dofs=dofs,
            up=_array(m.up),
            metadata=dict(m.metadata),
            limits=limits,
            renderer=m.renderer,
            server_version=m.server_version,
            template_vertices=_array(m.template_vertices, columns=3)
            if len(m.template_vertices)
            else None,
            template_faces=_array(m.template_faces, np.int32, 3) if len(m.template_faces) else None,
        )


# ------------------------------------------------------------------------------------------------
# Results of frames.


@dataclass
class ViewScore:
    """How the fitted body matches one observed view."""

    camera: str
    precision: float  # |F_H ∩ F_I| / |F_H|, [0, 1]
    recall: float  # |F_H ∩ F_I| / |F_I|, [0, 1]
    cost: float  # the view's silhouette cost (seed Eq. 5), >= 0


@dataclass
class Silhouette:
    """A rendered silhouette of one camera (an 8-bit single-channel PNG, 255 = body)."""

    camera: str
    width: int  # pixels
    height: int  # pixels
    png: bytes
    foreground_pixels: int

    def mask(self) -> np.ndarray:
        """The silhouette as an H×W bool array (True = body)."""
        return png.foreground(self.png)

    @classmethod
    def from_proto(cls, m) -> "Silhouette":
        return cls(m.camera, m.width, m.height, bytes(m.png), m.foreground_pixels)


@dataclass
class FrameError:
    """Why an accepted frame has no body."""

    code: int  # a google.rpc.Code value (3 INVALID_ARGUMENT, 1 CANCELLED, 13 INTERNAL, ...)
    message: str


@dataclass
class FrameResult:
    """The fit of one frame.

    joints:      (J, 3) fitted 3D joints, world metres, in joint_names order (the model's).
    vertices:    (V, 3) float32 fitted mesh, world metres, the template's vertex order; None unless
                 FitOptions.return_vertices.
    silhouettes: camera name -> Silhouette of the fitted body; empty unless
                 FitOptions.return_silhouettes.
    rest_joints: (J, 3) the sequence shape's joints in the rest pose, body frame metres; None unless
                 FitOptions.return_rest_joints.
    error:       set when the fit of this accepted frame failed (the body fields are then empty).
    """

    index: int
    timestamp_s: float
    params: BodyParams
    joint_names: List[str]
    joints: np.ndarray
    measurements: Dict[str, float]  # metres; "volume" in m³
    views: List[ViewScore]
    cost: float  # mean silhouette cost over the observed views, >= 0
    precision: float  # mean over the observed views, [0, 1]
    recall: float  # mean over the observed views, [0, 1]
    evaluations: int  # hypotheses evaluated
    fit_seconds: float
    queue_seconds: float
    tracked: bool  # started from the previous frame's body
    stopped: bool  # cancelled or out of time: the best body so far
    vertices: Optional[np.ndarray] = None
    silhouettes: Dict[str, Silhouette] = field(default_factory=dict)
    rest_joint_names: List[str] = field(default_factory=list)
    rest_joints: Optional[np.ndarray] = None
    error: Optional[FrameError] = None

    @property
    def ok(self) -> bool:
        """The frame was fitted (it has a body)."""
        return self.error is None

    def joint(self, name: str) -> np.ndarray:
        """The (3,) world position of a joint by name; KeyError naming it when absent."""
        try:
            return self.joints[self.joint_names.index(name)]
        except ValueError:
            raise KeyError(f"no joint '{name}' (joints: {', '.join(self.joint_names)})") from None

    @classmethod
    def from_proto(cls, m) -> "FrameResult":
        error = FrameError(m.error.code, m.error.message) if m.HasField("error") else None
        return cls(
            index=m.index,
            timestamp_s=m.timestamp_s,
            params=BodyParams.from_proto(m.params),
            joint_names=[j.name for j in m.joints],
            joints=np.array([[j.x, j.y, j.z] for j in m.joints]).reshape(-1, 3),
            measurements={x.name: x.value for x in m.measurements},
            views=[ViewScore(v.camera, v.precision, v.recall, v.cost) for v in m.views],
            cost=m.cost,
            precision=m.precision,
            recall=m.recall,
            evaluations=m.evaluations,
            fit_seconds=m.fit_seconds,
            queue_seconds=m.queue_seconds,
            tracked=m.tracked,
            stopped=m.stopped,
            vertices=_array(m.vertices, np.float32, 3) if len(m.vertices) else None,
            silhouettes={s.camera: Silhouette.from_proto(s) for s in m.silhouettes},
            rest_joint_names=[j.name for j in m.rest_joints],
            rest_joints=np.array([[j.x, j.y, j.z] for j in m.rest_joints]).reshape(-1, 3)
            if len(m.rest_joints)
            else None,
            error=error,
        )


@dataclass
class FitResult:
    """The answer of one Fit call."""

    results: List[FrameResult]  # one per frame, in order
    seconds: float  # wall time of the call on the daemon, as FitResponse.seconds reports it
    wall_seconds: float = 0.0  # wall time of the call seen by the client (transfer included)

    @property
    def precision(self) -> float:
        """Mean precision over the fitted frames (nan when none was fitted)."""
        v = [r.precision for r in self.results if r.ok]
        return float(np.mean(v)) if v else float("nan")

    @property
    def recall(self) -> float:
        """Mean recall over the fitted frames (nan when none was fitted)."""
        v = [r.recall for r in self.results if r.ok]
        return float(np.mean(v)) if v else float("nan")


@dataclass
class SequenceShape:
    """A fitted sequence's posture-invariant shape (CloseSession with shape frames).

    vertices: (V, 3) float32, body frame metres, the template's order.
    """

    frames: int
    measurements: Dict[str, float]
    spread: Dict[str, float]  # standard deviation of each measurement over the frames
    variation_mm: float  # mean vertex distance of the frames' shapes to it after rigid alignment
    variation_sd_mm: float
    vertices: np.ndarray
    seconds: float

    @classmethod
    def from_proto(cls, m) -> "SequenceShape":
        return cls(
            frames=m.frames,
            measurements={x.name: x.value for x in m.measurements},
            spread={x.name: x.value for x in m.spread},
            variation_mm=m.variation_mm,
            variation_sd_mm=m.variation_sd_mm,
            vertices=_array(m.vertices, np.float32, 3),
            seconds=m.seconds,
        )


# ------------------------------------------------------------------------------------------------
# Jobs.


class JobState(enum.IntEnum):
    """Where a job is (scape.v1.JobState)."""

    UNSPECIFIED = 0
    QUEUED = 1
    RUNNING = 2
    SUCCEEDED = 3
    FAILED = 4
    CANCELLED = 5

    @property
    def ended(self) -> bool:
        return self in (JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED)


@dataclass
class JobProgress:
    """Progress of the frame a job is fitting."""

    frame_index: int
    stage: str  # "coarse", "medium", "fine" or "refine"
    layer: int  # annealing layers done for this frame
    layers: int  # annealing layers of this frame in all
    best_cost: float
    evaluations: int


@dataclass
class Job:
    """A background fit (SubmitJob). Times are Unix seconds, 0 = not yet."""

    job_id: str
    label: str
    state: JobState
    frames_total: int
    frames_done: int
    progress: JobProgress
    error_code: int  # google.rpc.Code of a FAILED or CANCELLED job, 0 otherwise
    error_message: str
    created_unix_s: float
    started_unix_s: float
    finished_unix_s: float
    results: List[FrameResult] = field(default_factory=list)  # get_job(include_results=True)

    @property
    def ended(self) -> bool:
        return self.state.ended

    @classmethod
    def from_proto(cls, m) -> "Job":
        p = m.progress
        return cls(
            job_id=m.job_id,
            label=m.label,
            state=JobState(m.state),
            frames_total=m.frames_total,
            frames_done=m.frames_done,
            progress=JobProgress(
                p.frame_index, p.stage, p.layer, p.layers, p.best_cost, p.evaluations
            ),
            error_code=m.error_code,
            error_message=m.error_message,
            created_unix_s=m.created_unix_s,
            started_unix_s=m.started_unix_s,
            finished_unix_s=m.finished_unix_s,
            results=[FrameResult.from_proto(r) for r in m.results],
        )


@dataclass
class JobUpdate:
    """One WatchJob message: the job's state and the results finished since the last update."""

    job: Job
    new_results: List[FrameResult]

    @classmethod
    def from_proto(cls, m) -> "JobUpdate":
        return cls(Job.from_proto(m.job), [FrameResult.from_proto(r) for r in m.new_results])


def results_from_protos(messages: Sequence) -> List[FrameResult]:
    return [FrameResult.from_proto(m) for m in messages]
