"""The estimator node's parameters, all read once at startup: name -> (default, descriptor).

Besides these the node declares ``limits.*`` (``ebrake_common.ros.input_guard.MeasurementLimits``).
Table and meaning: docs/nodes.md, "estimator_node".
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ebrake_common.plant_step import rate_descriptor
from ebrake_estimator.peak_evidence import PARAMETER_TABLE, PeakEvidenceParams
from ebrake_estimator.pipeline import KINDS, EstimatorSettings


def _float(description: str, low: float, high: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, floating_point_range=[FloatingPointRange(from_value=low, to_value=high)]
    )


def _int(description: str, low: int, high: int) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, integer_range=[IntegerRange(from_value=low, to_value=high)])


def parameter_table() -> dict[str, tuple[object, ParameterDescriptor]]:
    """Every parameter of the node in declaration order, with the defaults of the settings it feeds."""
    defaults, evidence = EstimatorSettings(), PeakEvidenceParams()
    kinds = ParameterDescriptor(
        description="estimator: the MC-dropout MLP, the window least-squares baseline or streaming RLS",
        additional_constraints="one of: " + ", ".join(KINDS),
    )
    return {
        "kind": ("mlp", kinds),
        "model_path": ("", ParameterDescriptor(description="trained artifact (.pt); empty: the package's model")),
        "samples": (defaults.samples, _int("MC-dropout passes S, 1", 2, 100_000)),
        "window": (defaults.window, _int("pairs n per window (must match the model), 1", 1, 1000)),
        "decimation": (defaults.decimation, _int("estimate every N plant steps (rate on sim time), 1", 1, 1000)),
        "seed": (0, _int("seed of the MC-dropout masks, 1", 0, 2**31 - 1)),
        "degraded_threshold": (
            defaults.degraded_threshold,
            _float("normalized sigma above which the estimate is DEGRADED, 1", 0.0, 10.0),
        ),
        "stale_time": (defaults.stale_time, _float("age of the newest pair beyond which STALE, s", 0.0, 10.0)),
        "aircraft_file": ("", ParameterDescriptor(description="aircraft YAML for the load model; empty: P180")),
        **{
            f"evidence.{name}": (getattr(evidence, name), _float(text, low, high))
            for name, text, low, high in PARAMETER_TABLE
        },
        "rate_hz": (1000.0, rate_descriptor()),
    }
