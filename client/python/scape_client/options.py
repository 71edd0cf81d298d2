"""Fit options (scape.v1.FitOptions): every field None = the daemon's default.

The daemon checks the ranges and names the bad field (INVALID_ARGUMENT, e.g.
`options.cold.particles: ...`); this module only turns the dataclasses into the message and back.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Dict, Optional

from ._stubs import pb
from .errors import InputError


@dataclass
class SearchOptions:
    """Annealed particle search of one kind of frame (cold or tracked)."""

    particles: Optional[int] = None  # per annealing layer, 4..10000
    layers: Optional[int] = None  # annealing layers, 1..200
    refine_sweeps: Optional[int] = None  # local refinement sweeps after the search, 0..20
    outline_iterations: Optional[int] = None  # Levenberg-Marquardt iterations on outlines, 0..200

    def to_proto(self, m) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None:
                _set(m, f.name, v, "SearchOptions")

    @classmethod
    def from_proto(cls, m) -> "SearchOptions":
        return cls(
            particles=m.particles or None,
            layers=m.layers or None,
            refine_sweeps=m.refine_sweeps if m.HasField("refine_sweeps") else None,
            outline_iterations=m.outline_iterations if m.HasField("outline_iterations") else None,
        )


@dataclass
class FitOptions:
    """Options of a session, a Fit call or a job (fitting_service.proto, FitOptions).

    threads: evaluating threads of one frame's search; betas: shape coefficients searched; seed:
    the same seed gives the same fit; frame_time_budget_s: seconds per frame (0 none);
    return_vertices / return_silhouettes / return_rest_joints: what the results carry;
    known_measurements: measurements of the person the fit's shape keeps, by the model's control
    names (ModelInfo.controls: "height" in metres, "weight" in kg, ...).
    """

    cold: SearchOptions = field(default_factory=SearchOptions)
    track: SearchOptions = field(default_factory=SearchOptions)
    threads: Optional[int] = None
    betas: Optional[int] = None
    seed: Optional[int] = None
    frame_time_budget_s: Optional[float] = None
    shape_frames: Optional[int] = None
    lost_threshold: Optional[float] = None
    hierarchical: Optional[bool] = None
    cost_a: Optional[float] = None
    low_detail_faces: Optional[int] = None
    return_vertices: bool = False
    return_silhouettes: bool = False
    return_rest_joints: bool = False
    kinematic_jumps: Optional[bool] = None
    shape_rounds: Optional[int] = None
    motion_prior_stddev: Optional[float] = None
    supersample: Optional[int] = None
    cold_restarts: Optional[int] = None
    motion_prediction: Optional[float] = None
    known_measurements: Optional[Dict[str, float]] = None

    def to_proto(self, m=None):
        """Fills (or makes) a scape.v1.FitOptions; InputError naming a field of the wrong type."""
        m = m if m is not None else pb.FitOptions()
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            if f.name in ("cold", "track"):
                if not isinstance(v, SearchOptions):
                    raise InputError(
                        f"FitOptions.{f.name}: a SearchOptions, got {type(v).__name__}"
                    )
                v.to_proto(getattr(m, f.name))
            elif f.name == "known_measurements":
                if not isinstance(v, dict) or not all(
                    isinstance(k, str) and isinstance(x, (int, float)) for k, x in v.items()
                ):
                    raise InputError(
                        "FitOptions.known_measurements: a dict of name -> number, got "
                        f"{v!r}"
                    )
                m.known_measurements.update({k: float(x) for k, x in v.items()})
            else:
                _set(m, f.name, v, "FitOptions")
        return m

    @classmethod
    def from_proto(cls, m) -> "FitOptions":
        out = cls(
            cold=SearchOptions.from_proto(m.cold),
            track=SearchOptions.from_proto(m.track),
            threads=m.threads or None,
            frame_time_budget_s=m.frame_time_budget_s,
            return_vertices=m.return_vertices,
            return_silhouettes=m.return_silhouettes,
            return_rest_joints=m.return_rest_joints,
            known_measurements=dict(m.known_measurements) or None,
        )
        for name in (
            "betas",
            "seed",
            "shape_frames",
            "lost_threshold",
            "hierarchical",
            "cost_a",
            "low_detail_faces",
            "kinematic_jumps",
            "shape_rounds",
            "motion_prior_stddev",
            "supersample",
            "cold_restarts",
            "motion_prediction",
        ):
            if m.HasField(name):
                setattr(out, name, getattr(m, name))
        return out


def _set(message, name: str, value, owner: str) -> None:
    try:
        setattr(message, name, value)
    except (TypeError, ValueError) as e:
        raise InputError(f"{owner}.{name}: {value!r} does not fit the field ({e})") from None
