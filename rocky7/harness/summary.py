"""What one mission run reports: the contract between the executive and the batch harness.

``rocky7 run`` writes ``summary.json`` in the run folder from a
:class:`RunSummary`; ``rocky7 batch`` turns each into one table row
(:meth:`RunSummary.to_row`).  Every column is in SI units with the unit in its
name (issue 7): ``_m``, ``_s``, ``_rad``, ``_Wh``.

Pure Python (no numpy, no pandas), so it can be imported anywhere.

Determinism: a run summary is **byte-identical on one machine; equal within the stated tolerances across
machines**.  The same seed gives the same run, byte for byte, in any process and with any number of batch
workers on one machine.  Another CPU takes other SIMD paths in NumPy's float64 ``sin``/``cos``/``exp``,
other OpenBLAS kernels and other OpenCV code paths (each about 1 ulp apart), so its summaries differ in the
last digits; :data:`SUMMARY_TOLERANCES` states, for every float field, how far two machines' values of one
run may differ and why, and :func:`compare_summaries` is the comparison that golden files and
``bench/bench_machines.py`` use.  Each summary records the machine that produced it (``machine_cpu``,
``numpy_version``, ``opencv_version``).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

SUMMARY_SCHEMA = "rocky7.summary/1"

STATUS_SUCCESS = "success"  # every command completed (or was skipped by its policy)
STATUS_FAILED = "failed"  # the mission aborted: a command faulted under `or abort`, a budget ran out
STATUS_ERROR = "error"  # the simulation itself crashed or exceeded its wall-time limit (a defect, not a result)
STATUSES = (STATUS_SUCCESS, STATUS_FAILED, STATUS_ERROR)

PERCEPTION_MODES = ("stereo", "oracle")


@dataclass(frozen=True)
class RunSpec:
    """One run: a mission on a terrain with a seed.  Frozen, hashable, stamped into every row."""

    mission: str  # path of the .r7 file, as given
    terrain: str | None = None  # None: the mission's own `terrain` setting
    seed: int | None = None  # None: the mission's own seed
    perception: str = "stereo"  # "stereo" | "oracle" (ground-truth hazards, for comparison only)
    localization: str = "lander"  # "lander" (colored-cylinder fix) | "beacon" (radio beacon + sun sensor)
    wall_time_limit: float | None = None  # [s] a run longer than this ends with status "error"

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTION_MODES:
            raise ValueError(f"perception must be one of {PERCEPTION_MODES}, not {self.perception!r}")

    def key(self) -> str:
        """A deterministic hash of the options, the same in every process (not Python's hash())."""
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class RunSummary:
    # what ran
    mission: str
    terrain: str
    seed: int
    perception: str
    # how it ended
    status: str  # one of STATUSES
    failure_reason: str | None = None  # e.g. "no path found after 24 turns", "energy budget exceeded"
    failure_category: str | None = None  # rocky7.failures code of the fault that ended the run ("plan.infeasible"
    # when the harness found the plan infeasible on this terrain and seed; the rover's own code is then in
    # extra["rover_failure_category"])
    failed_command: int | None = None  # id of the command that faulted
    failed_op: str | None = None
    failed_source: str | None = None  # "FILE:LINE:COL" of the statement that made it
    plan_feasible: bool | None = None  # the harness's check of the plan on ground truth (None: not checked)
    plan_issues: str | None = None  # what is infeasible ("; "-separated, each with its source line)
    commands_done: int = 0
    commands_total: int = 0
    # the run
    sim_time_s: float = 0.0
    distance_m: float = 0.0  # driven by the true vehicle
    path_efficiency: float | None = None  # straight-line goal-to-goal distance / distance driven (<= 1)
    collisions: int = 0
    max_tilt_rad: float = 0.0
    final_localization_error_m: float = 0.0
    max_localization_error_m: float = 0.0
    energy_Wh: float = 0.0
    stereo_frames: int = 0
    spectrometer_readings: int = 0
    spectrometer_matched: int = 0  # readings whose best library match is the rock's true material
    digs_ok: int = 0
    digs_failed: int = 0
    burial_ok: bool | None = None  # None: the mission buries nothing
    seismometer_cover_m: float | None = None  # soil above the buried seismometer
    wall_time_s: float = 0.0
    options_key: str = ""
    run_dir: str = ""
    # the machine that produced the run (rocky7.provenance): results agree across machines only within
    # SUMMARY_TOLERANCES, so every row says where it was computed
    machine_cpu: str = ""
    numpy_version: str = ""
    opencv_version: str = ""
    extra: dict[str, Any] = field(default_factory=dict)  # anything else a run wants to record

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, not {self.status!r}")

    def to_row(self) -> dict[str, Any]:
        """One flat row for the batch table (``extra`` left out)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}

    def to_json(self) -> str:
        d = {"schema": SUMMARY_SCHEMA, **asdict(self)}
        return json.dumps(d, indent=2, sort_keys=False) + "\n"

    @classmethod
    def from_json(cls, text: str) -> "RunSummary":
        d = json.loads(text)
        if d.pop("schema", None) != SUMMARY_SCHEMA:
            raise ValueError(f"not a {SUMMARY_SCHEMA} document")
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown summary fields: {sorted(unknown)}")
        return cls(**d)


ROW_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(RunSummary) if f.name != "extra")


# --------------------------------------------------------------------------------------------- tolerances


@dataclass(frozen=True)
class Tolerance:
    """How far two machines' values of one float field of one run may differ: ``abs_`` + ``rel`` * |expected|.

    Golden files store the value rounded to ``decimals`` places, a tenth of the absolute tolerance or finer,
    so that rounding never uses up the tolerance.
    """

    abs_: float  # in the field's own unit
    rel: float  # of the expected value's magnitude
    reason: str

    @property
    def decimals(self) -> int:
        return max(0, math.ceil(-math.log10(self.abs_ / 10.0)))

    def allows(self, expected: float, actual: float) -> bool:
        if not (math.isfinite(expected) and math.isfinite(actual)):
            return expected == actual or (math.isnan(expected) and math.isnan(actual))
        return abs(actual - expected) <= self.abs_ + self.rel * abs(expected)

    def describe(self) -> str:
        return f"{self.abs_:g}" + (f" + {self.rel:g} x |value|" if self.rel else "")


# Every float a summary can hold, by its flattened name ("extra.KEY" for the extra dict; a list of floats
# shares its key's tolerance).  What one ulp grows into over a run, measured between an Intel Xeon and an
# AMD EPYC over the twelve golden runs (bench/RESULTS-machines.md): at most 0.74 mm of distance (a 21 m
# survey), 0.25 mm of localization error, 3.6 ms of simulated time, 5e-5 Wh.  Each tolerance is 5x or more
# above what was seen and well below the smallest real change of its kind (one motion of another length,
# one more stereo look or control decision: centimetres, seconds, 0.01 Wh).
_MM = 1e-3
SUMMARY_TOLERANCES: dict[str, Tolerance] = {
    "sim_time_s": Tolerance(0.05, 0.0, "[s] seen 3.6 ms apart between machines; the clock advances in "
                            "decisions of 1 s or more (a stereo look is several s)"),
    "distance_m": Tolerance(5 * _MM, 0.0, "[m] seen 0.74 mm apart between machines over a 21 m survey; "
                            "a different motion is at least centimetres"),
    "path_efficiency": Tolerance(1e-3, 0.0, "[1] a ratio of lengths: seen 3e-6 apart; 5 mm over the "
                                 "shortest mission's 5 m"),
    "max_tilt_rad": Tolerance(1e-3, 0.0, "[rad] 0.06 deg: the chassis pose over the same ground, from "
                              "height samples that differ in the last digits"),
    "final_localization_error_m": Tolerance(2 * _MM, 0.0, "[m] seen 0.25 mm apart between machines; a "
                                            "different fix or motion moves it by centimetres"),
    "max_localization_error_m": Tolerance(2 * _MM, 0.0, "[m] as the final localization error"),
    "energy_Wh": Tolerance(2e-3, 0.0, "[Wh] 48 W for 0.05 s is 7e-4 Wh (the time tolerance at full "
                           "power); one more motion or look is 0.01 Wh or more"),
    "seismometer_cover_m": Tolerance(1 * _MM, 0.0, "[m] soil heights over a hole dug where the rover "
                                     "believes it is: 0.25 mm of pose difference moves them less"),
    "extra.battery_state_of_charge": Tolerance(1e-4, 0.0, "[1] the energy tolerance over the battery's "
                                               "capacity is under 1e-5; stored rounded to 6 places"),
    "extra.solar_Wh": Tolerance(2e-3, 0.0, "[Wh] as energy_Wh"),
    "extra.sample_m3": Tolerance(2e-7, 0.0, "[m^3] 0.2 cm^3 of a 40 cm^3 sample: the scoop's volume from "
                                 "soil heights at positions 0.25 mm apart"),
    "extra.sample_returned_m3": Tolerance(2e-7, 0.0, "[m^3] as extra.sample_m3"),
    "extra.seismometer_xy_m": Tolerance(2 * _MM, 0.0, "[m] where the seismometer went: the pose's tolerance"),
}

# fields that differ from machine to machine or run to run by design: left out of golden documents
MACHINE_FIELDS = ("wall_time_s", "run_dir", "machine_cpu", "numpy_version", "opencv_version")


def _tolerance_key(name: str) -> str:
    return name.split("[", 1)[0]


def tolerance_for(name: str) -> Tolerance | None:
    """The declared tolerance of a flattened field name (``extra.key[i]`` shares ``extra.key``'s), or None."""
    return SUMMARY_TOLERANCES.get(_tolerance_key(name))


def within_tolerance(name: str, expected: float, actual: float) -> bool:
    """Whether ``actual`` is within the declared tolerance of field ``name`` (KeyError when it has none)."""
    return SUMMARY_TOLERANCES[_tolerance_key(name)].allows(expected, actual)


def flatten_summary(doc: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A summary document as {"field" | "extra.key" | "key[i]": value}; a list also gives "key[]": its length."""
    out: dict[str, Any] = {}
    for k, v in doc.items():
        if isinstance(v, Mapping):
            out.update(flatten_summary(v, f"{prefix}{k}."))
        elif isinstance(v, (list, tuple)):
            out[f"{prefix}{k}[]"] = len(v)
            for i, x in enumerate(v):
                out[f"{prefix}{k}[{i}]"] = x
        else:
            out[f"{prefix}{k}"] = v
    return out


def _is_float(v: Any) -> bool:
    return isinstance(v, float) and not isinstance(v, bool)


def compare_summaries(expected: Mapping[str, Any], actual: Mapping[str, Any]) -> list[str]:
    """Every way ``actual`` differs from ``expected`` (two summary documents as dicts, e.g. from JSON).

    Discrete values (strings, integers, booleans, None, the keys present) must be equal; floats must be
    within :data:`SUMMARY_TOLERANCES` of each other.  A float field without a declared tolerance is a
    difference in itself, so a new field cannot slip through uncompared.  ``MACHINE_FIELDS`` are skipped.
    Returns one line per difference; empty when the two agree.
    """
    fe = {k: v for k, v in flatten_summary(expected).items() if k not in MACHINE_FIELDS}
    fa = {k: v for k, v in flatten_summary(actual).items() if k not in MACHINE_FIELDS}
    out: list[str] = []
    for k in sorted(set(fe) | set(fa)):
        if k not in fe or k not in fa:
            out.append(f"{k}: {'only in actual' if k not in fe else 'missing from actual'}")
            continue
        e, a = fe[k], fa[k]
        if _is_float(e) or _is_float(a):
            tol = tolerance_for(k)
            if tol is None:
                out.append(f"{k}: a float field without a declared tolerance (add it to SUMMARY_TOLERANCES)")
            elif not (isinstance(e, (int, float)) and isinstance(a, (int, float))) \
                    or isinstance(e, bool) or isinstance(a, bool):
                out.append(f"{k}: expected {e!r}, got {a!r}")
            elif not tol.allows(float(e), float(a)):
                out.append(f"{k}: expected {e!r}, got {a!r} (differs by {abs(float(a) - float(e)):.3g}, "
                           f"tolerance {tol.describe()})")
        elif e != a or type(e) is not type(a):
            out.append(f"{k}: expected {e!r}, got {a!r}")
    return out


def _round_floats(v: Any, name: str) -> Any:
    if _is_float(v):
        tol = tolerance_for(name)
        if tol is None:
            raise KeyError(f"{name}: a float field without a declared tolerance (add it to SUMMARY_TOLERANCES)")
        return round(v, tol.decimals) if math.isfinite(v) else v
    if isinstance(v, Mapping):
        return {k: _round_floats(x, f"{name}.{k}" if name else k) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_round_floats(x, f"{name}[{i}]") for i, x in enumerate(v)]
    return v


def golden_document(summary: RunSummary) -> dict[str, Any]:
    """The summary as a golden file holds it: without ``MACHINE_FIELDS``, every float rounded to its
    tolerance's ``decimals`` (readable, and machine-independent in all but knife-edge roundings, which
    :func:`compare_summaries` absorbs)."""
    d = {"schema": SUMMARY_SCHEMA, **asdict(summary)}
    for k in MACHINE_FIELDS:
        d.pop(k, None)
    return _round_floats(d, "")


def golden_text(summary: RunSummary) -> str:
    return json.dumps(golden_document(summary), indent=2) + "\n"
