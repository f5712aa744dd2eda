"""The judge during a run: what really happened, beside what the rover did (DESIGN.md, "the harness is the judge").

The onboard software reports what it measured and decided; it never sees ground truth.  This module, attached
to the executive by the harness (:meth:`RunJudge.attach`), adds the truth to the run's record as it happens:

- the trajectory: the TRUE pose beside the rover's estimate after every control decision (``trajectory.csv``);
- path efficiency: the straight lines between successive goals as truly reached, over the distance truly
  driven during ``goto`` commands (``RunMetrics.goal_line_m`` / ``goto_driven_m``);
- each spectrometer reading judged against the designated rock's true material (the rock of ``rock near P
  within R``, ``rocky7.world.science.designated_rock``; a spot on the soil beside it is a failed
  identification; a point target is judged by what the spot is mostly on): the ``spectrum`` event gains
  ``true``, ``spot_material``, ``on_target``, ``matched`` and the spot, ``RunMetrics.spectrometer_matched``
  counts, ``spectra.csv`` gets its row, ``spectrum-<id>.png`` its figure against the true material;
- where a dig, a dump and the burial really were, and the burial check in the terrain (the seismometer
  inside its hole under at least ``MIN_COVER`` of soil), the sample's return to the lander measured in the
  terrain's soil volume: the ``dug`` / ``dumped`` / ``buried`` events, ``RunMetrics.burial_ok``,
  ``seismometer_cover_m`` and the extras ``sample_returned``, ``sample_returned_m3``, ``seismometer_xy_m``;
  the figures of the holes (``hole-<id>.png``).

Events are enriched through the executive's annotator hook (:meth:`~rocky7.rover.executive.Executive.add_annotator`):
the executive calls it before it stores and publishes an event and never looks at what it adds.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SPECTRA_COLUMNS = ("command", "src", "time_s", "local_solar_time_s", "target", "approach", "true_material",
                   "spot_material", "spot_fraction", "on_target", "best_match", "score_rad", "confidence", "margin_rad",
                   "dust_fraction", "matched", "second_match", "spot_x_m", "spot_y_m", "spot_z_m", "spot_distance_m",
                   "spot_diameter_m", "emission_angle_rad", "rock_id", "materials")


@dataclass(frozen=True)
class TrajectoryRecord:
    """One row of trajectory.csv: true and estimated pose after a control decision."""

    time: float
    command: int | None
    true_x: float
    true_y: float
    true_heading: float
    true_tilt: float
    est_x: float
    est_y: float
    est_heading: float
    est_tilt: float


class RunJudge:
    """Ground truth beside one executive's run (module docstring)."""

    def __init__(self, executive: Any) -> None:
        self.ex = executive
        self.world = executive.world
        self.trajectory: list[TrajectoryRecord] = []
        self._goto_start: tuple[tuple[float, float], float] | None = None
        self._spectra_started = False
        self._matcher: Any = None
        self._digs_at_start = 0

    @classmethod
    def attach(cls, executive: Any) -> "RunJudge":
        j = cls(executive)
        executive.add_annotator(j.annotate)
        executive.add_recorder(j.record)
        return j

    # ---- the trajectory ------------------------------------------------------------------------------------
    def record(self, time: float, command: int | None, est_x: float, est_y: float, est_heading: float,
               est_tilt: float) -> None:
        t = self.world.truth()
        self.trajectory.append(TrajectoryRecord(time, command, t.x, t.y, t.heading, t.tilt, est_x, est_y,
                                                est_heading, est_tilt))

    # ---- events --------------------------------------------------------------------------------------------
    def annotate(self, machine: str, event: str, command: Any, detail: str,
                 data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        if machine == "executive" and event == "command-start":
            self._digs_at_start = len(self._science.record.digs) if self.world.has_science else 0
        if machine == "executive" and command is not None and command.op == "goto":
            if event == "command-start":
                self._goto_start = (self.world.true_xy(), float(self.world.distance))
            elif event == "command-done" and self._goto_start is not None:
                (ax, ay), d0 = self._goto_start
                bx, by = self.world.true_xy()
                self.ex.metrics.goal_line_m += math.hypot(bx - ax, by - ay)
                self.ex.metrics.goto_driven_m += self.world.distance - d0
            return detail, data
        if command is None:
            return detail, data
        handler = getattr(self, "_" + event.replace("-", "_"), None)
        if machine in ("manipulation", "vision") and handler is not None:
            return handler(command, detail, data)
        if (machine == "manipulation" and event == "fault" and command.op == "dig" and self.world.has_science
                and len(self._science.record.digs) > self._digs_at_start):
            self._draw_hole(command, dig=True)
        return detail, data

    @property
    def _science(self) -> Any:
        return self.world.science

    def _spectrum(self, command: Any, detail: str, data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        view, reading = self._science.record.readings[-1]
        true, on_target = self.spectrometer_truth(command.params.target, view)
        matched = data["best"] == true
        self.ex.metrics.spectrometer_matched += int(matched)
        c = view.spot.centre
        detail = (f"{detail}; true {true} " + ("[match]" if matched else "[MISMATCH]")
                  + ("" if on_target is None else f", {on_target:.0%} of the spot on the rock"))
        data = {"best": data["best"], "true": true, "spot_material": view.true_material, "on_target": on_target,
                "score": data["score"], "confidence": data["confidence"], "matched": matched,
                "spot": [c[0], c[1], c[2]], **data}
        if self.ex.run_dir is not None:
            match = self._match(reading)
            self._write_spectrum(command, data, view, match, matched, true, on_target)
            p = self._product(f"spectrum-{command.id}.png")
            from rocky7.draw.science import draw_spectrum_match
            from rocky7.draw.science_run import spectrum_title

            self.ex.pictures.draw(draw_spectrum_match, reading.wavelengths, reading.reflectance, match,
                                  self._science.library, p, true_material=true,
                                  title=spectrum_title(data["target"], data["approach"], data["local_solar_time"]))
        return detail, data

    def spectrometer_truth(self, target: Any, view: Any) -> tuple[str, float | None]:
        """(true material, fraction of the spot on the target rock) of one reading (module docstring)."""
        from rocky7.commands import RockTarget
        from rocky7.world.science import designated_rock

        if isinstance(target, RockTarget):
            rock = designated_rock(self.world.terrain, target)
            if rock is not None:
                return rock.material, float(view.rock_fractions.get(rock.id, 0.0))
        return view.true_material, None

    def _match(self, reading: Any) -> Any:
        if self._matcher is None:
            from rocky7.science.matching import Matcher

            self._matcher = Matcher(self._science.library)
        return self._matcher.match(reading.reflectance)

    def _laser_spot(self, command: Any, detail: str, data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        view = self._science.view
        c = view.spot.centre
        return (f"680 nm spot at ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m{detail}",
                {"x": c[0], "y": c[1], "z": c[2], **data})

    def _dug(self, command: Any, detail: str, data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        rec = self._science.record.digs[-1]
        self._draw_hole(command, dig=True)
        more, cover = self._burial_again()
        return detail + more, {"x": rec.x, "y": rec.y, "depth": data["depth"], "removed": rec.removed,
                               "sample": data["sample"], "passes": data["passes"], **cover}

    def _dumped(self, command: Any, detail: str, data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        rec = self._science.record.dumps[-1]
        m = self.ex.metrics
        m.extra["sample_returned"] = bool(rec.at_lander) or bool(m.extra.get("sample_returned"))
        m.extra["sample_returned_m3"] = (float(m.extra.get("sample_returned_m3", 0.0))
                                         + (rec.lander_soil_gain if rec.at_lander else 0.0))
        detail = (f"{detail} at ({rec.x:.2f}, {rec.y:.2f}) m, {rec.distance_to_lander:.2f} m from the lander"
                  + (" - sample returned" if rec.at_lander else ""))
        more, cover = self._burial_again()
        return detail + more, {"x": rec.x, "y": rec.y, **data, "at_lander": rec.at_lander,
                               "lander_soil_gain": rec.lander_soil_gain, **cover}

    def _burial_again(self) -> tuple[str, dict[str, Any]]:
        """A dig or dump after the burial that changed the soil over the seismometer (the world judges the
        burial again, ``ScienceWorld._rejudge_burial``): the metrics follow, and the event says so."""
        rec = self._science.record.burial
        m = self.ex.metrics
        if rec is None or m.seismometer_cover_m is None or float(rec.cover) == m.seismometer_cover_m:
            return "", {}
        m.burial_ok = bool(rec.ok)
        m.seismometer_cover_m = float(rec.cover)
        return (f"; the seismometer now has {rec.cover * 100:.1f} cm of soil above it"
                + ("" if rec.ok else f" - NOT OK: {rec.note}"),
                {"seismometer_cover": rec.cover, "burial_ok": rec.ok})

    def _buried(self, command: Any, detail: str, data: dict[str, Any]) -> tuple[str, dict[str, Any]]:
        rec = self._science.record.burial
        m = self.ex.metrics
        m.burial_ok = bool(rec.ok)
        m.seismometer_cover_m = float(rec.cover)
        m.extra["seismometer_xy_m"] = [round(rec.x, 6), round(rec.y, 6)]
        self._draw_hole(command, dig=False)
        detail = (f"seismometer at ({rec.x:.2f}, {rec.y:.2f}) m, bottom {rec.bottom_z * 100:.1f} cm, "
                  f"{rec.cover * 100:.1f} cm of soil above it" + ("" if rec.ok else f" - NOT OK: {rec.note}"))
        return detail, {**data, "x": rec.x, "y": rec.y, "bottom_z": rec.bottom_z, "cover": rec.cover, "ok": rec.ok}

    # ---- products --------------------------------------------------------------------------------------------
    def _product(self, name: str) -> Path:
        p = Path(self.ex.run_dir) / name
        self.ex.products.append(p)
        return p

    def _draw_hole(self, command: Any, *, dig: bool) -> None:
        sw = self._science
        if self.ex.run_dir is None or sw.last_patch is None or not sw.record.digs:
            return
        from rocky7.draw.science_run import draw_hole

        rec = sw.record.digs[-1]
        p = self._product(f"hole-{command.id}.png")
        if dig:
            self.ex.pictures.draw(draw_hole, sw.last_patch, p, dig=rec, title=f"dig at ({rec.x:.2f}, {rec.y:.2f}) m")
        else:
            b = sw.record.burial
            self.ex.pictures.draw(draw_hole, sw.last_patch, p, dig=rec, burial=b,
                                  title=f"seismometer burial at ({b.x:.2f}, {b.y:.2f}) m")

    def _write_spectrum(self, command: Any, data: dict[str, Any], view: Any, match: Any, matched: bool, true: str,
                        on_target: float | None) -> None:
        path = Path(self.ex.run_dir) / "spectra.csv"
        new = not self._spectra_started  # the first reading of this run starts the file afresh
        self._spectra_started = True
        c = view.spot.centre
        row = [command.id, str(command.src), f"{float(self.world.time):.3f}", f"{data['local_solar_time']:.3f}",
               data["target"], data["approach"], true, view.true_material,
               f"{view.fractions[view.true_material]:.4f}", "" if on_target is None else f"{on_target:.4f}",
               match.name, f"{match.score:.6f}", f"{match.confidence:.6f}", f"{match.margin:.6f}",
               "" if match.dust_fraction is None else f"{match.dust_fraction:.4f}", int(matched),
               match.ranked[1][0] if len(match.ranked) > 1 else "", f"{c[0]:.4f}", f"{c[1]:.4f}", f"{c[2]:.4f}",
               f"{view.spot.distance:.4f}", f"{math.sqrt(view.spot.minor_diameter * view.spot.major_diameter):.4f}",
               f"{view.spot.emission_angle:.4f}", "" if view.rock_id is None else view.rock_id,
               ";".join(f"{k}={v:.3f}" for k, v in sorted(view.fractions.items()))]
        with path.open("w" if new else "a", encoding="utf-8", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            if new:
                w.writerow(SPECTRA_COLUMNS)
            w.writerow(row)
        if path not in self.ex.products:
            self.ex.products.append(path)
