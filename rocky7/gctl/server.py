"""The planner's web server (``rocky7 plan``): a Starlette app on 127.0.0.1, served by uvicorn.

Access: every request carries the server's random token, as Jupyter's do: ``?token=...`` in the URL the
command prints (the page then sends it in an ``X-Rocky7-Token`` header, and a same-site cookie set on
the first visit covers the images); anything else is refused with 403.  The page and its script are
package data (``rocky7/gctl/static``): nothing is fetched from outside.

Endpoints (JSON in and out; a malformed request is a 4xx with ``{"error": message}``, never a traceback):

* ``GET  /``                      the page; ``/static/*`` its script and style
* ``GET  /api/state``             the site, the panorama's frames, the mission's text and file name
* ``GET  /api/frame/{i}.png``     a left image of the panorama; ``/api/top.png`` the operators' top view;
  ``/api/truth.png`` the ground truth's heights (the page's "truth" toggle)
* ``POST /api/designate``         ``{frame, u, v}`` -> the designated point or the reason it is refused
* ``POST /api/compile``           ``{text}`` or ``{path}`` -> the diagnostics of ``rocky7 check`` (same
  messages), the planned points, the static estimate against the budget
* ``POST /api/save``              ``{path, text}``: only inside the folder the server started in
* ``POST /api/run``               ``{path}``: ``rocky7 run`` of the saved file in a separate process;
  ``GET /api/run/{id}`` its progress, then its summary and trajectory; ``/runs/{id}/`` its folder
"""

from __future__ import annotations

import json
import math
import os
import secrets
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Route

STATIC = Path(__file__).resolve().parent / "static"
TOKEN_HEADER = "x-rocky7-token"
TOKEN_COOKIE = "rocky7_token"
MAX_BODY = 1_000_000  # [bytes] a mission text is a few kB; anything larger is refused
RUN_FILES = ("summary.json", "trajectory.csv", "trajectory.png", "events.jsonl", "queue.json", "energy.csv",
             "error.log")


class BadRequest(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


# ----------------------------------------------------------------------------- runs


@dataclass
class RunJob:
    id: str
    mission: str  # as given to rocky7 run (relative to the root)
    out: Path
    proc: subprocess.Popen
    started: float = field(default_factory=time.monotonic)
    log: list[str] = field(default_factory=list)

    def status(self) -> dict[str, Any]:
        code = self.proc.poll()
        events = self.out / "events.jsonl"
        n, last = 0, None
        try:
            with events.open(encoding="utf-8") as fh:
                for line in fh:
                    n += 1
                    last = line
        except OSError:
            pass
        progress: dict[str, Any] = {"events": n, "wall_s": round(time.monotonic() - self.started, 1)}
        if last:
            try:
                ev = json.loads(last)
                progress.update(sim_s=ev.get("t"), command=ev.get("command"), op=ev.get("op"), src=ev.get("src"))
            except ValueError:
                pass
        out: dict[str, Any] = {"id": self.id, "mission": self.mission, "running": code is None,
                               "progress": progress, "folder": f"/runs/{self.id}/", "folder_path": str(self.out)}
        if code is None:
            return out
        out["exit_code"] = code
        out["log"] = "".join(self.log)[-4000:]
        summ = self.out / "summary.json"
        if summ.is_file():
            d = json.loads(summ.read_text(encoding="utf-8"))
            d.pop("schema", None)
            from rocky7.failures import CATEGORIES

            # a summary written before failure categories existed has none
            cat = d.setdefault("failure_category", None)
            d["failure_category_text"] = CATEGORIES.get(cat) if cat else None
            # when the harness judged the plan infeasible, the rover's own code is kept beside it
            d["rover_failure_category"] = (d.get("extra") or {}).get("rover_failure_category")
            out["summary"] = d
        out["trajectory"] = _trajectory(self.out / "trajectory.csv")
        return out


def _trajectory(path: Path) -> list[list[float]]:
    """The true path [[x, y], ...] [m] of a run folder's trajectory.csv."""
    import csv

    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    pts = []
    for r in rows:
        try:
            pts.append([round(float(r["true_x_m"]), 3), round(float(r["true_y_m"]), 3)])
        except (KeyError, ValueError):
            continue
    return pts


class Runs:
    def __init__(self, root: Path, run_root: Path, terrain: str | None, seed: int | None) -> None:
        self.root = root
        self.run_root = run_root
        self.terrain = terrain
        self.seed = seed
        self.jobs: dict[str, RunJob] = {}
        self.lock = threading.Lock()

    def start(self, mission: str) -> RunJob:
        with self.lock:
            n = len(self.jobs) + 1
            rid = f"{n:03d}-{Path(mission).stem}"
            out = self.run_root / rid
            cmd = [sys.executable, "-m", "rocky7.cli", "run", mission, "--out", str(out), "--no-progress"]
            if self.terrain is not None:
                cmd += ["--terrain", self.terrain]
            if self.seed is not None:
                cmd += ["--seed", str(self.seed)]
            out.parent.mkdir(parents=True, exist_ok=True)
            proc = subprocess.Popen(cmd, cwd=self.root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, text=True, encoding="utf-8", errors="replace")
            job = RunJob(rid, mission, out, proc)
            threading.Thread(target=self._drain, args=(job,), daemon=True).start()
            self.jobs[rid] = job
            return job

    @staticmethod
    def _drain(job: RunJob) -> None:
        assert job.proc.stdout is not None
        for line in job.proc.stdout:
            job.log.append(line)

    def stop_all(self) -> None:
        for job in self.jobs.values():
            if job.proc.poll() is None:
                job.proc.terminate()


# ----------------------------------------------------------------------------- the app


def _inside(root: Path, rel: str) -> Path:
    """``rel`` resolved under ``root``, or BadRequest 403 when it leaves it (``..``, absolute, a link)."""
    if not isinstance(rel, str) or not rel.strip():
        raise BadRequest(400, "'path' must be a non-empty string: the mission file, relative to the planner's folder")
    p = (root / rel).resolve()
    if p != root and root not in p.parents:
        raise BadRequest(403, f"{rel}: outside the folder the planner was started in ({root}); "
                              "save the mission inside it")
    return p


def _shown(root: Path, p: Path) -> str:
    return str(p.relative_to(root))


class Planner:
    """The server's state: the site, the folder it may write in, the runs."""

    def __init__(self, site: Any, root: Path, *, mission: Path | None, terrain: str | None, seed: int | None,
                 token: str | None = None, run_root: Path | None = None) -> None:
        self.site = site
        self.root = Path(root).resolve()
        self.mission = mission
        self.token = token or secrets.token_urlsafe(24)
        self.runs = Runs(self.root, Path(run_root) if run_root else self.root / "reports" / "plan-runs", terrain, seed)

    # -- helpers

    def authorised(self, request: Request) -> bool:
        given = request.query_params.get("token") or request.headers.get(TOKEN_HEADER) \
            or request.cookies.get(TOKEN_COOKIE) or ""
        return secrets.compare_digest(given.encode(), self.token.encode())

    async def body(self, request: Request) -> dict[str, Any]:
        raw = await request.body()
        if len(raw) > MAX_BODY:
            raise BadRequest(413, f"request body of {len(raw)} bytes is over the {MAX_BODY}-byte limit")
        try:
            d = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as err:
            raise BadRequest(400, f"request body is not JSON: {err}") from None
        if not isinstance(d, dict):
            raise BadRequest(400, "request body must be a JSON object")
        return d

    # -- endpoints

    async def index(self, request: Request) -> Response:
        resp = FileResponse(STATIC / "index.html", media_type="text/html")
        resp.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="strict")
        return resp

    async def static(self, request: Request) -> Response:
        name = request.path_params["name"]
        p = (STATIC / name).resolve()
        if STATIC not in p.parents or not p.is_file():
            raise BadRequest(404, f"/static/{name}: no such file")
        return FileResponse(p)

    async def state(self, request: Request) -> Response:
        text, path = "", ""
        if self.mission is not None:
            m = (self.root / self.mission).resolve()
            # a mission outside the start folder is saved inside it, under its own name
            path = _shown(self.root, m) if self.root in m.parents else m.name
            if m.is_file():
                text = m.read_text(encoding="utf-8", errors="replace")
        if not text:
            i = self.site.info
            text = (f'mission "Planned from the lander\'s images"\n\nterrain {i.terrain} seed {i.seed}\n'
                    f"lander at ({i.lander[0]:g} m, {i.lander[1]:g} m)\nstart at ({i.start[0]:g} m, {i.start[1]:g} m) "
                    f"heading 90 deg\n\nreturn to lander\n")
        from rocky7.gctl.designate import SIGMA_DISPARITY
        from rocky7.world.lander_camera import LANDER_BASELINE, LANDER_HFOV, LANDER_MAST_HEIGHT

        i = self.site.info
        return JSONResponse({
            "path": path or "planned.r7", "text": text,
            "site": {"terrain": i.terrain, "seed": i.seed, "width_m": i.width, "length_m": i.length,
                     "lander": list(i.lander), "start": list(i.start)},
            "camera": {"baseline_m": LANDER_BASELINE, "hfov_deg": math.degrees(LANDER_HFOV),
                       "mast_height_m": LANDER_MAST_HEIGHT, "sigma_disparity_px": SIGMA_DISPARITY,
                       "ifov_rad": self.site.ifov},
            "top": {"cell_m": 0.1, "scale": 3, "height_lo_m": self.site.h_lo, "height_hi_m": self.site.h_hi},
            "frames": self.site.frames_json(),
        })

    async def frame(self, request: Request) -> Response:
        try:
            i = int(request.path_params["i"])
        except ValueError:
            raise BadRequest(400, "frame index must be an integer") from None
        if not 0 <= i < len(self.site.frames):
            raise BadRequest(404, f"no frame {i}: the panorama has frames 0..{len(self.site.frames) - 1}")
        return Response(self.site.frame_png(i), media_type="image/png")

    async def top(self, request: Request) -> Response:
        return Response(self.site.top_png(), media_type="image/png")

    async def truth(self, request: Request) -> Response:
        return Response(self.site.truth_png(), media_type="image/png")

    async def designate(self, request: Request) -> Response:
        d = await self.body(request)
        try:
            frame, u, v = int(d["frame"]), float(d["u"]), float(d["v"])
        except KeyError as err:
            raise BadRequest(400, f"designate needs 'frame', 'u' and 'v' (missing {err})") from None
        except (TypeError, ValueError):
            raise BadRequest(400, "'frame' must be an integer, 'u' and 'v' numbers (pixels of the left image)"
                             ) from None
        if not 0 <= frame < len(self.site.frames):
            raise BadRequest(400, f"no frame {frame}: the panorama has frames 0..{len(self.site.frames) - 1}")
        res = self.site.designate(frame, u, v)
        return JSONResponse(res.to_dict())

    def compile(self, text: str | None, rel: str | None) -> dict[str, Any]:
        from dsl.compiler import compile_file, compile_text
        from dsl.estimate import estimate
        from dsl.includes import display_path

        # file names as `rocky7 check` shows them: relative to the working folder (the planner's folder)
        p = _inside(self.root, rel) if rel is not None else self.root / "planned.r7"
        res = compile_file(p) if text is None else compile_text(text, display_path(p), base=p)
        out: dict[str, Any] = {
            "ok": res.ok,
            "diagnostics": [d.to_dict() | {"text": d.format()} for d in res.diagnostics],
            "plan": [], "estimate": None, "budget": None,
        }
        if res.queue is not None:
            est = estimate(res.queue)
            s = res.queue.settings
            out["estimate"] = {"time_s": est.time, "energy_Wh": est.energy, "distance_m": est.distance}
            out["budget"] = {"time_s": s.budget_time, "energy_Wh": s.budget_energy}
            out["plan"] = _plan(res.queue)
            for item in out["plan"]:
                item["frames"] = self.site.project(item["x"], item["y"])
        return out

    async def compile_ep(self, request: Request) -> Response:
        d = await self.body(request)
        text, rel = d.get("text"), d.get("path")
        if text is None and rel is None:
            raise BadRequest(400, "compile needs 'text' (the mission) or 'path' (a mission file)")
        if text is not None and not isinstance(text, str):
            raise BadRequest(400, "'text' must be a string")
        if rel is not None and not isinstance(rel, str):
            raise BadRequest(400, "'path' must be a string")
        if text is None and not _inside(self.root, rel).is_file():
            raise BadRequest(404, f"{rel}: no such mission file")
        # the compiler runs in a thread of its own (big stack): keep it off the event loop
        from starlette.concurrency import run_in_threadpool

        return JSONResponse(await run_in_threadpool(self.compile, text, rel))

    async def save(self, request: Request) -> Response:
        d = await self.body(request)
        text, rel = d.get("text"), d.get("path")
        if not isinstance(text, str):
            raise BadRequest(400, "save needs 'text', the mission, as a string")
        p = _inside(self.root, rel)
        if p.suffix != ".r7":
            raise BadRequest(400, f"{rel}: a mission file's name ends in .r7")
        if p.is_dir():
            raise BadRequest(400, f"{rel}: is a folder")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(p.name + ".tmp")
            tmp.write_text(text, encoding="utf-8", newline="\n")
            os.replace(tmp, p)
        except OSError as err:
            raise BadRequest(500, f"{rel}: cannot write: {err.strerror or err}") from None
        return JSONResponse({"saved": _shown(self.root, p), "bytes": len(text.encode("utf-8"))})

    async def run(self, request: Request) -> Response:
        d = await self.body(request)
        rel = d.get("path")
        p = _inside(self.root, rel)
        if not p.is_file():
            raise BadRequest(404, f"{rel}: no such mission file (save it first)")
        job = self.runs.start(_shown(self.root, p))
        return JSONResponse({"id": job.id, "folder": f"/runs/{job.id}/"})

    async def run_status(self, request: Request) -> Response:
        job = self.runs.jobs.get(request.path_params["id"])
        if job is None:
            raise BadRequest(404, f"no run {request.path_params['id']!r}")
        return JSONResponse(job.status())

    async def run_file(self, request: Request) -> Response:
        job = self.runs.jobs.get(request.path_params["id"])
        if job is None:
            raise BadRequest(404, f"no run {request.path_params['id']!r}")
        name = request.path_params.get("name", "")
        if not name:
            links = "".join(f'<li><a href="{f.name}">{f.name}</a></li>' for f in sorted(job.out.iterdir())
                            if f.is_file()) if job.out.is_dir() else ""
            return HTMLResponse(f"<!doctype html><meta charset=utf-8><title>run {job.id}</title>"
                                f"<h1>run {job.id}</h1><p>{job.out}</p><ul>{links}</ul>")
        p = (job.out / name).resolve()
        if job.out.resolve() not in p.parents or not p.is_file():
            raise BadRequest(404, f"{name}: no such file in run {job.id}")
        return FileResponse(p)


def make_app(planner: Planner) -> Starlette:
    def guarded(fn):
        async def endpoint(request: Request) -> Response:
            if not planner.authorised(request):
                return PlainTextResponse("403: this planner needs its access token: open the URL that "
                                         "`rocky7 plan` printed (it ends in ?token=...)", status_code=403)
            try:
                return await fn(request)
            except BadRequest as err:
                return JSONResponse({"error": err.message}, status_code=err.status)
        return endpoint

    p = planner
    routes = [
        Route("/", guarded(p.index)),
        Route("/static/{name:path}", guarded(p.static)),
        Route("/api/state", guarded(p.state)),
        Route("/api/frame/{i}.png", guarded(p.frame)),
        Route("/api/top.png", guarded(p.top)),
        Route("/api/truth.png", guarded(p.truth)),
        Route("/api/designate", guarded(p.designate), methods=["POST"]),
        Route("/api/compile", guarded(p.compile_ep), methods=["POST"]),
        Route("/api/save", guarded(p.save), methods=["POST"]),
        Route("/api/run", guarded(p.run), methods=["POST"]),
        Route("/api/run/{id}", guarded(p.run_status)),
        Route("/runs/{id}/", guarded(p.run_file)),
        Route("/runs/{id}/{name:path}", guarded(p.run_file)),
    ]

    async def not_found(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"{request.url.path}: not found"}, status_code=404)

    async def not_allowed(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"{request.method} {request.url.path}: method not allowed"}, status_code=405)

    async def crashed(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"internal error: {type(exc).__name__}: {exc}"}, status_code=500)

    return Starlette(routes=routes, exception_handlers={404: not_found, 405: not_allowed, 500: crashed})


def _plan(queue: Any) -> list[dict[str, Any]]:
    """The planned points of a compiled mission: every goto's goal and every target a command acts on,
    with the source line that made it (for drawing on the panorama and the top view)."""
    from rocky7 import commands as cq

    out = []
    for c in queue.commands:
        p = c.params
        tgt = getattr(p, "target", None) or getattr(p, "at", None)
        if tgt is None:
            continue
        if isinstance(tgt, cq.RockTarget):
            x, y, kind = tgt.near_x, tgt.near_y, "rock"
        else:
            x, y, kind = tgt.x, tgt.y, "point"
        out.append({"op": p.op, "kind": kind, "name": getattr(tgt, "name", None), "x": round(float(x), 3),
                    "y": round(float(y), 3), "line": c.src.line,
                    "within": round(float(tgt.within), 3) if isinstance(tgt, cq.RockTarget) else None})
    return out
