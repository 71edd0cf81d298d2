"""The exceptions of the client: one base class, local input errors and daemon errors."""

from __future__ import annotations

import grpc


class ScapeError(Exception):
    """Anything the client reports."""


class InputError(ScapeError, ValueError):
    """Bad local input, found before anything is sent: a capture folder that is not one, a rig
    file that does not parse, a mask whose shape is not its camera's size, an option out of range.
    The message names the file, the camera or the field."""


class RpcError(ScapeError):
    """A call the daemon (or the channel) ended with a status other than OK.

    Attributes:
      code: the grpc.StatusCode (UNAUTHENTICATED, INVALID_ARGUMENT, NOT_FOUND, ...).
      details: the daemon's message, naming the bad field where there is one.
      method: the RPC's name ("Fit", "StreamFit", ...).
      address: host:port of the daemon.
      trailing_metadata: the call's trailing metadata as (key, value) pairs (may be empty).
    """

    def __init__(
        self,
        code: grpc.StatusCode,
        details: str,
        method: str,
        address: str,
        trailing_metadata=(),
    ):
        self.code = code
        self.details = details or ""
        self.method = method
        self.address = address
        self.trailing_metadata = tuple(trailing_metadata or ())
        super().__init__(f"{address}: {method}: {code.name}: {self.details}")

    @classmethod
    def from_grpc(cls, error: grpc.RpcError, method: str, address: str) -> "RpcError":
        """The RpcError of a grpc call error (a grpc.Call that failed)."""
        code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
        details = error.details() if hasattr(error, "details") else str(error)
        trailing = ()
        if hasattr(error, "trailing_metadata"):
            try:
                trailing = error.trailing_metadata() or ()
            except Exception:  # a channel-level failure has none
                trailing = ()
        return cls(code, details, method, address, trailing)
