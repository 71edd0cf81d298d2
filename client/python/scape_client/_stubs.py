"""The generated protobuf and gRPC modules of scape/v1/fitting_service.proto.

They are made at build time, never committed: the build's target `scape_python_stubs` runs
  protoc -I proto --python_out=GEN --grpc_python_out=GEN \
         --plugin=protoc-gen-grpc_python=/usr/bin/grpc_python_plugin scape/v1/fitting_service.proto
into GEN = <build>/client/python/gen, which holds scape/v1/fitting_service_pb2.py and
fitting_service_pb2_grpc.py (the latter imports `scape.v1.fitting_service_pb2`, so GEN itself must
be on sys.path). They are found on sys.path (PYTHONPATH=GEN), or in the folder SCAPE_PYTHON_STUBS
names, which is then put on sys.path.
"""

from __future__ import annotations

import os
import sys


def _load():
    try:
        from scape.v1 import fitting_service_pb2, fitting_service_pb2_grpc  # noqa: F401

        return fitting_service_pb2, fitting_service_pb2_grpc
    except ImportError as first:
        folder = os.environ.get("SCAPE_PYTHON_STUBS", "")
        if folder and os.path.isfile(os.path.join(folder, "scape", "v1", "fitting_service_pb2.py")):
            if folder not in sys.path:
                sys.path.insert(0, folder)
            for name in ("scape.v1", "scape"):  # drop a failed namespace lookup
                sys.modules.pop(name, None)
            from scape.v1 import fitting_service_pb2, fitting_service_pb2_grpc  # noqa: F811

            return fitting_service_pb2, fitting_service_pb2_grpc
        raise ImportError(
            "scape_client: the generated stubs scape/v1/fitting_service_pb2*.py are not importable "
            f"({first}). Build them with `cmake --build BUILD --target scape_python_stubs` and put "
            "BUILD/client/python/gen on PYTHONPATH (or name it in SCAPE_PYTHON_STUBS)."
        ) from first


pb, pb_grpc = _load()
