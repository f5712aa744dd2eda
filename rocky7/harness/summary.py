"""What one mission run reports: the contract between the executive and the batch harness.

``rocky7 run`` writes ``summary.json`` in the run folder from a
:class:`RunSummary`; ``rocky7 batch`` turns each into one table row
(:meth:`RunSummary.to_row`).  Every column is in SI units with the unit in its
name (issue 7): ``_m``, ``_s``, ``_rad``, ``_Wh``.

Pure Python (no numpy, no pandas), so it can be imported anywhere.
"""

from __future__ import annotations

import hashlib
import json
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
