"""The client of one scaped daemon (service scape.v1.ScapeFitter, fitting_service.proto).

Credentials as the C++ client (client/scape_client.h): TLS with a CA file (or the system's roots),
optionally a client certificate for mutual TLS and a name to check the certificate against; a
bearer token sent as `authorization: Bearer <token>` on every call. Retries where they are safe:
calls that only read (GetModelInfo, GetJob, ListJobs, GetMetrics) and Fit are tried again on
UNAVAILABLE and RESOURCE_EXHAUSTED; calls that create something (CreateSession, SubmitJob) only
when the daemon cannot have taken the call (could not be reached, shutting down, at capacity).
Streams are not resumed. Errors are RpcError (status code, the daemon's message, method, address)
or InputError (bad local input, found before sending).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Dict, Iterable, Iterator, List, Optional, Tuple, Union

import grpc
from google.protobuf import json_format

from ._stubs import pb, pb_grpc
from .capture import Capture, FrameLike, Rig, as_frames, frame_to_proto, load_capture
from .errors import InputError, RpcError
from .options import FitOptions
from .results import (
    BodyParams,
    FitResult,
    FrameResult,
    Job,
    JobState,
    JobUpdate,
    ModelInfo,
    SequenceShape,
    Silhouette,
)

# What the fitting calls take as a sequence: a capture folder's path, a loaded Capture, or frames
# (Frame objects or camera -> view mappings) with a rig.
Sequence = Union[str, os.PathLike, Capture, Iterable[FrameLike]]

_IDEMPOTENT, _CREATES = "idempotent", "creates"


def _read(path: str, what: str) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise InputError(f"{what}: {path}: cannot read ({e.strerror})") from None


@dataclass
class CloseResult:
    """What CloseSession answered."""

    frames_fitted: int  # frames the session fitted in all
    shape: Optional[SequenceShape]  # when asked for with shape_frames > 0


class Client:
    """A connection to one daemon at `address` (host:port).

    token / token_file: the bearer token (a file's first line). tls: TLS with the system's roots;
    on as well when ca_file or cert_file is given. ca_file: CA of the daemon's certificate (PEM).
    cert_file, key_file: client certificate chain and key for mutual TLS (both or neither).
    server_name: the name to check the daemon's certificate against instead of the host.
    timeout_s: deadline of each unary call and of watching a job, seconds (None: none); streams
    have none. retries: further tries of a safe call, >= 0, the pauses starting at
    retry_backoff_s seconds and doubling (at most 2 s). max_message_bytes: largest message sent
    or received. check_views: PNG views are checked (8-bit single channel, the camera's size)
    before they are sent; False sends them as given and leaves the checks to the daemon.
    """

    def __init__(
        self,
        address: str = "127.0.0.1:50051",
        *,
        token: Optional[str] = None,
        token_file: Optional[str] = None,
        tls: bool = False,
        ca_file: Optional[str] = None,
        cert_file: Optional[str] = None,
        key_file: Optional[str] = None,
        server_name: Optional[str] = None,
        timeout_s: Optional[float] = None,
        retries: int = 2,
        retry_backoff_s: float = 0.2,
        max_message_bytes: int = 64 << 20,
        check_views: bool = True,
    ):
        if not isinstance(address, str) or ":" not in address:
            raise InputError(f"address: {address!r} is not host:port")
        if (cert_file is None) != (key_file is None):
            raise InputError("cert_file and key_file go together (mutual TLS)")
        if token is not None and token_file is not None:
            raise InputError("token and token_file: give one")
        if timeout_s is not None and not timeout_s > 0:
            raise InputError(f"timeout_s: must be > 0 (or None for no deadline), got {timeout_s}")
        if retries < 0:
            raise InputError(f"retries: must be >= 0, got {retries}")
        if token_file is not None:
            text = _read(token_file, "token_file").decode("utf-8", "replace")
            token = text.splitlines()[0] if text else ""
        self.address = address
        self.timeout_s = timeout_s
        self.retries = retries
        self.retry_backoff_s = retry_backoff_s
        self.check_views = check_views
        self._metadata: Tuple[Tuple[str, str], ...] = (
            (("authorization", f"Bearer {token}"),) if token else ()
        )
        options = [
            ("grpc.max_send_message_length", int(max_message_bytes)),
            ("grpc.max_receive_message_length", int(max_message_bytes)),
        ]
        if server_name:
            options.append(("grpc.ssl_target_name_override", server_name))
        if tls or ca_file or cert_file:
            credentials = grpc.ssl_channel_credentials(
                root_certificates=_read(ca_file, "ca_file") if ca_file else None,
                private_key=_read(key_file, "key_file") if key_file else None,
                certificate_chain=_read(cert_file, "cert_file") if cert_file else None,
            )
            self._channel = grpc.secure_channel(address, credentials, options=options)
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        self._stub = pb_grpc.ScapeFitterStub(self._channel)

    # -- plumbing ----------------------------------------------------------------------------------

    def close(self) -> None:
        """Closes the channel (open streams end with CANCELLED)."""
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def wait_until_ready(self, timeout_s: float = 10.0) -> None:
        """Waits until the channel is connected; RpcError UNAVAILABLE when it is not in time."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout_s)
        except grpc.FutureTimeoutError:
            raise RpcError(
                grpc.StatusCode.UNAVAILABLE,
                f"no connection within {timeout_s} s",
                "connect",
                self.address,
            ) from None

    def _retryable(self, e: grpc.RpcError, safety: str) -> bool:
        code = e.code()
        if code == grpc.StatusCode.RESOURCE_EXHAUSTED:
            return True
        if code != grpc.StatusCode.UNAVAILABLE:
            return False
        if safety == _IDEMPOTENT:
            return True
        details = e.details() or ""
        # A call that creates something is tried again only when the daemon cannot have taken it.
        taken = ("failed to connect", "onnection refused", "shutting down")
        return any(s in details for s in taken)

    def _unary(self, method: str, request, safety: str = _IDEMPOTENT, deadline: bool = True):
        call = getattr(self._stub, method)
        for attempt in range(self.retries + 1):
            try:
                return call(
                    request,
                    timeout=self.timeout_s if deadline else None,
                    metadata=self._metadata,
                )
            except grpc.RpcError as e:
                if attempt >= self.retries or not self._retryable(e, safety):
                    raise RpcError.from_grpc(e, method, self.address) from None
                time.sleep(min(2.0, self.retry_backoff_s * (2**attempt)))
        raise AssertionError("unreachable")

    @staticmethod
    def _sequence(
        sequence: Sequence, rig: Optional[Rig], fps: float
    ) -> Tuple[Rig, Iterator]:
        """(rig, frames) of a sequence argument."""
        if isinstance(sequence, (str, os.PathLike)):
            sequence = load_capture(os.fspath(sequence), fps=fps)
        if isinstance(sequence, Capture):
            return (rig or sequence.rig), sequence.iter_frames()
        if rig is None:
            raise InputError("rig: needed when frames are given without a capture folder")
        if isinstance(sequence, (bytes, dict)):
            raise InputError("frames: a sequence of frames is needed, not a single one")
        return rig, as_frames(sequence, fps)

    @staticmethod
    def _options(options: Optional[FitOptions]):
        if options is None:
            return pb.FitOptions()
        if not isinstance(options, FitOptions):
            raise InputError(f"options: a FitOptions is needed, got {type(options).__name__}")
        return options.to_proto()

    def _fill(self, request, sequence, options, rig, start, fps) -> None:
        r, frames = self._sequence(sequence, rig, fps)
        r.to_proto(request.rig)
        request.options.CopyFrom(self._options(options))
        if start is not None:
            start.to_proto(request.start)
        for f in frames:
            frame_to_proto(f, r, request.frames.add(), check=self.check_views)
        if not request.frames:
            raise InputError("frames: the sequence has no frames")

    # -- model and metrics -------------------------------------------------------------------------

    def model_info(self, include_template: bool = False) -> ModelInfo:
        """The daemon's model (skeleton, DOFs, shape components) and limits; with
        include_template also its template mesh."""
        m = self._unary("GetModelInfo", pb.GetModelInfoRequest(include_template=include_template))
        return ModelInfo.from_proto(m)

    def metrics(self) -> Dict:
        """The daemon's counters (fitting_service.proto, Metrics) as a dict with proto field
        names; `methods` is a list of per-RPC dicts."""
        m = self._unary("GetMetrics", pb.GetMetricsRequest())
        return json_format.MessageToDict(
            m, preserving_proto_field_name=True, including_default_value_fields=True
        )

    # -- fits --------------------------------------------------------------------------------------

    def fit(
        self,
        sequence: Sequence,
        options: Optional[FitOptions] = None,
        *,
        rig: Optional[Rig] = None,
        start: Optional[BodyParams] = None,
        fps: float = 30.0,
    ) -> FitResult:
        """Fits a whole sequence in one Fit call: a capture folder (path or Capture), or frames
        with `rig`. start: the first frame's starting body. fps: timestamps of frames numbered
        by the client (index / fps)."""
        request = pb.FitRequest()
        self._fill(request, sequence, options, rig, start, fps)
        t0 = time.monotonic()
        response = self._unary("Fit", request)
        return FitResult(
            [FrameResult.from_proto(r) for r in response.results],
            response.seconds,
            time.monotonic() - t0,
        )

    def session(
        self,
        rig: Union[Rig, Capture],
        options: Optional[FitOptions] = None,
        *,
        start: Optional[BodyParams] = None,
        label: str = "",
    ) -> "Session":
        """Opens a fitting session (CreateSession) on the rig; use as a context manager to close
        it. The options in force, the daemon's defaults filled in, are in Session.options."""
        if isinstance(rig, Capture):
            rig = rig.rig
        if not isinstance(rig, Rig):
            raise InputError(f"rig: a Rig is needed, got {type(rig).__name__}")
        request = pb.CreateSessionRequest(label=label)
        rig.to_proto(request.rig)
        request.options.CopyFrom(self._options(options))
        if start is not None:
            start.to_proto(request.start)
        m = self._unary("CreateSession", request, _CREATES)
        return Session(self, rig, m)

    def stream(
        self,
        sequence: Sequence,
        options: Optional[FitOptions] = None,
        *,
        rig: Optional[Rig] = None,
        start: Optional[BodyParams] = None,
        fps: float = 30.0,
        label: str = "scape_client stream",
    ) -> Iterator[FrameResult]:
        """Streams a sequence through a new session (StreamFit) and yields each frame's result
        as it arrives, in frame order; the session is closed at the end. Frames are encoded and
        checked as they are sent, so frames may come from a generator (e.g. a camera)."""
        r, frames = self._sequence(sequence, rig, fps)  # a bad folder fails here, not later
        self._options(options)

        def results() -> Iterator[FrameResult]:
            with self.session(r, options, start=start, label=label) as s:
                yield from s.stream(frames, fps=fps)

        return results()

    # -- jobs --------------------------------------------------------------------------------------

    def submit_job(
        self,
        sequence: Sequence,
        options: Optional[FitOptions] = None,
        *,
        rig: Optional[Rig] = None,
        start: Optional[BodyParams] = None,
        label: str = "",
        fps: float = 30.0,
    ) -> Job:
        """Submits a sequence as a background job (SubmitJob); returns the job (QUEUED or
        RUNNING)."""
        request = pb.SubmitJobRequest(label=label)
        self._fill(request, sequence, options, rig, start, fps)
        return Job.from_proto(self._unary("SubmitJob", request, _CREATES))

    def get_job(self, job_id: str, include_results: bool = False) -> Job:
        """A job's state, with its results so far when include_results."""
        request = pb.GetJobRequest(job_id=job_id, include_results=include_results)
        return Job.from_proto(self._unary("GetJob", request))

    def watch_job(self, job_id: str, include_results: bool = True) -> Iterator[JobUpdate]:
        """Yields the job's state after every change until it ends (WatchJob); with
        include_results each update carries the results finished since the previous one. The
        client's timeout_s bounds the whole watch."""
        request = pb.WatchJobRequest(job_id=job_id, include_results=include_results)
        call = self._stub.WatchJob(request, timeout=self.timeout_s, metadata=self._metadata)
        try:
            for m in call:
                yield JobUpdate.from_proto(m)
        except grpc.RpcError as e:
            raise RpcError.from_grpc(e, "WatchJob", self.address) from None
        finally:
            call.cancel()  # no-op once the call has ended; ends it when the caller stops early

    def wait_job(self, job_id: str) -> Job:
        """Watches a job until it ends; returns its last state with every result (fetched with
        GetJob when the watch did not deliver them all)."""
        last = None
        results: List[FrameResult] = []
        for u in self.watch_job(job_id, include_results=True):
            last = u.job
            results.extend(u.new_results)
        if last is None or not last.ended:
            raise RpcError(
                grpc.StatusCode.UNKNOWN,
                f"job {job_id}: the watch ended before the job did",
                "WatchJob",
                self.address,
            )
        if len(results) != last.frames_done:
            return self.get_job(job_id, include_results=True)
        last.results = results
        return last

    def cancel_job(self, job_id: str) -> Job:
        """Cancels a job (FAILED_PRECONDITION when it already ended); returns its state."""
        return Job.from_proto(self._unary("CancelJob", pb.CancelJobRequest(job_id=job_id)))

    def list_jobs(self, state: Optional[JobState] = None, limit: int = 0) -> List[Job]:
        """The daemon's jobs, newest first, without results; only those in `state` when given,
        at most `limit` (0: all)."""
        request = pb.ListJobsRequest(state=int(state or 0), limit=limit)
        return [Job.from_proto(j) for j in self._unary("ListJobs", request).jobs]

    # -- rendering ---------------------------------------------------------------------------------

    def render(self, rig: Union[Rig, Capture], body: BodyParams) -> Dict[str, Silhouette]:
        """Silhouettes of a body in a rig (through a temporary session): camera name ->
        Silhouette, rig order."""
        with self.session(rig, label="scape_client render") as s:
            return s.render(body)

    def render_measured(
        self, rig: Union[Rig, Capture], body: BodyParams, measurements: Dict[str, float]
    ) -> Tuple[Dict[str, Silhouette], Dict[str, float]]:
        """The body shaped from measurements (the model's controls, ModelInfo.controls: "height"
        in metres, "weight" in kg, ...; the others the most likely for them) in a rig: its
        silhouettes (camera name -> Silhouette) and every control's value on it."""
        with self.session(rig, label="scape_client render") as s:
            return s.render_measured(body, measurements)


class Session:
    """A fitting session on the daemon (CreateSession): a rig, options and the tracking state of
    the frames fitted so far. Sessions without a call for idle_timeout_s are closed by the
    daemon. Use as a context manager, or call close()."""

    def __init__(self, client: Client, rig: Rig, m):
        self._client = client
        self.rig = rig
        self.session_id: str = m.session_id
        self.options: FitOptions = FitOptions.from_proto(m.options)
        self.idle_timeout_s: float = m.idle_timeout_s
        self.label: str = m.label
        self.cameras: List[str] = list(m.cameras)
        self.frames_accepted: Optional[int] = None  # of the last stream (trailing metadata)
        self.closed = False
        self._cut_stream = False  # the client cancelled a stream the daemon may still be ending

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.closed:
            try:
                self.close()
            except RpcError:
                if exc_type is None:
                    raise  # a close that fails on its own is reported; else the first error wins

    def stream(self, frames: Iterable[FrameLike], fps: float = 30.0) -> Iterator[FrameResult]:
        """Streams frames (Frame objects, or camera -> view mappings numbered from 0) through
        StreamFit and yields one result per frame, in order, as they arrive. A frame the client
        finds bad (InputError) ends the stream: the results of the frames before it are
        yielded, then the InputError is raised. Stopping the iteration early cancels the
        stream."""
        errors: List[BaseException] = []
        session_id = self.session_id
        rig = self.rig
        check = self._client.check_views

        def requests():
            first = True
            try:
                for f in as_frames(frames, fps):
                    r = pb.StreamFitRequest()
                    if first:
                        r.session_id = session_id
                        first = False
                    frame_to_proto(f, rig, r.frame, check=check)
                    yield r
            except Exception as e:  # reported to the caller after the accepted frames' results
                errors.append(e)

        c = self._client
        call = c._stub.StreamFit(requests(), metadata=c._metadata)
        ended = False
        try:
            for m in call:
                yield FrameResult.from_proto(m.result)
            ended = True
        except grpc.RpcError as e:
            ended = True
            if errors:
                raise errors[0] from None
            raise RpcError.from_grpc(e, "StreamFit", c.address) from None
        finally:
            if not ended:  # the caller stopped early: the daemon ends the stream after its fits
                call.cancel()
                self._cut_stream = True
        self.frames_accepted = None
        for key, value in call.trailing_metadata() or ():
            if key == "scape-frames-accepted":
                self.frames_accepted = int(value)
        if errors:
            raise errors[0]

    def render(self, body: BodyParams) -> Dict[str, Silhouette]:
        """Silhouettes of a body in the session's rig: camera name -> Silhouette, rig order."""
        request = pb.RenderRequest(session_id=self.session_id)
        body.to_proto(request.body)
        response = self._client._unary("Render", request)
        return {v.camera: Silhouette.from_proto(v) for v in response.views}

    def render_measured(
        self, body: BodyParams, measurements: Dict[str, float]
    ) -> Tuple[Dict[str, Silhouette], Dict[str, float]]:
        """The body shaped from measurements, in the session's rig: its silhouettes and every
        control's value on it (Client.render_measured)."""
        if not isinstance(measurements, dict) or not measurements:
            raise InputError("measurements: a non-empty dict of control name -> value is needed")
        request = pb.RenderRequest(session_id=self.session_id)
        body.to_proto(request.body)
        try:
            request.measurements.update({k: float(v) for k, v in measurements.items()})
        except (TypeError, ValueError) as e:
            raise InputError(f"measurements: {measurements!r} ({e})") from None
        response = self._client._unary("Render", request)
        views = {v.camera: Silhouette.from_proto(v) for v in response.views}
        return views, dict(response.measured)

    def close(self, shape_frames: int = 0) -> CloseResult:
        """Closes the session; with shape_frames > 0 also returns the posture-invariant shape of
        its fitted frames made from that many of them (the daemon takes about a second per
        frame; on an error the session stays open)."""
        request = pb.CloseSessionRequest(
            session_id=self.session_id, posture_invariant_shape_frames=shape_frames
        )
        # After a stream the client cut short, the daemon keeps the session busy until the frames
        # it was fitting stop (FAILED_PRECONDITION "has a stream"): wait for that, up to 30 s.
        end = time.monotonic() + 30
        while True:
            try:
                m = self._client._unary("CloseSession", request, _CREATES)
                break
            except RpcError as e:
                busy = e.code == grpc.StatusCode.FAILED_PRECONDITION and "stream" in e.details
                if not (self._cut_stream and busy and time.monotonic() < end):
                    raise
                time.sleep(0.05)
        self._cut_stream = False
        self.closed = True
        shape = (
            SequenceShape.from_proto(m.posture_invariant_shape)
            if m.HasField("posture_invariant_shape")
            else None
        )
        return CloseResult(m.frames_fitted, shape)
