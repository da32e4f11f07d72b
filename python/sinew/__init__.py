"""Sinew from Python: physiologically based motion editing with a musculoskeletal model.

    import sinew
    model = sinew.load_model("gait2392")             # or a path to .osim / Sinew .json
    motion = sinew.open_motion("walk", model=model)  # or a .bvh / .mot / .json path
    result = sinew.transform(motion, conditions={"strength": {"right_leg": 0.2}}, window=(0, 1.6))
    result.save("limp.mot"); result.report           # dict, as the CLI's --report
    so = sinew.static_optimization(motion)           # numpy arrays: forces, activations, residuals
    mine = sinew.motion_from_arrays(times, q, model=model)  # numpy in: times [s], q [T x nq]

Everything runs in Rust (the extension module ``sinew._native``) through the same entry points
as the ``sinew`` command line, so results equal the CLI's for the same inputs. Computation
releases the GIL. Units are SI: seconds, metres, radians, newtons, newton-metres.
``sinew.batch.run`` runs a manifest of clips x conditions locally, on Ray or on Dask.
"""

from ._native import (
    Model,
    Motion,
    Result,
    SinewError,
    __version__,
    load_model,
    motion_from_arrays,
    open_motion,
    static_optimization,
    transform,
    transform_job,
)
from . import batch

__all__ = [
    "Model",
    "Motion",
    "Result",
    "SinewError",
    "__version__",
    "batch",
    "load_model",
    "motion_from_arrays",
    "open_motion",
    "static_optimization",
    "transform",
    "transform_job",
]
