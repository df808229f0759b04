"""The estimator node's parameters, all read once at startup: name -> (default, descriptor).

Besides these the node declares ``limits.*`` (``ebrake_common.ros.input_guard.MeasurementLimits``).
Table and meaning: docs/nodes.md, "estimator_node".
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from ebrake_common.parameter_table import descriptor, rate_descriptor
from ebrake_estimator.peak_evidence import PARAMETER_TABLE, PeakEvidenceParams
from ebrake_estimator.pipeline import KINDS, EstimatorSettings


def parameter_table() -> dict[str, tuple[object, ParameterDescriptor]]:
    """Every parameter of the node in declaration order, with the defaults of the settings it feeds."""
    defaults, evidence = EstimatorSettings(), PeakEvidenceParams()
    kind = "estimator: the MC-dropout MLP, the window least-squares baseline or streaming RLS"
    return {
        "kind": ("mlp", descriptor(kind, choices=KINDS)),
        "model_path": ("", descriptor("trained artifact (.pt); empty: the package's model")),
        "samples": (defaults.samples, descriptor("MC-dropout passes S, 1", (2, 100_000))),
        "window": (defaults.window, descriptor("pairs n per window (must match the model), 1", (1, 1000))),
        "decimation": (
            defaults.decimation,
            descriptor("estimate every N plant steps (rate on sim time), 1", (1, 1000)),
        ),
        "seed": (0, descriptor("seed of the MC-dropout masks, 1", (0, 2**31 - 1))),
        "degraded_threshold": (
            defaults.degraded_threshold,
            descriptor("normalized sigma above which the estimate is DEGRADED, 1", (0.0, 10.0)),
        ),
        "stale_time": (defaults.stale_time, descriptor("age of the newest pair beyond which STALE, s", (0.0, 10.0))),
        "aircraft_file": ("", descriptor("aircraft YAML for the load model; empty: P180")),
        **{
            f"evidence.{name}": (getattr(evidence, name), descriptor(text, (low, high)))
            for name, text, low, high in PARAMETER_TABLE
        },
        "rate_hz": (1000.0, rate_descriptor()),
    }
