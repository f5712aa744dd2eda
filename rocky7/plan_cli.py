"""``rocky7 plan``: plan a mission in the browser by pointing at the lander's stereo images (GCTL,
paper section 4.2, Fig. 5).

Nothing heavy is imported at module level (``rocky7 check`` must start fast).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rocky7.errors import UserError

EXAMPLES = """\
examples:
  rocky7 plan                                   a new mission on the default terrain (mars_nominal, seed 0)
  rocky7 plan missions/spectro_survey.r7        the mission's terrain, seed, lander and start
  rocky7 plan new.r7 --terrain vl2 --seed 4 --port 8765

Prints a URL (http://127.0.0.1:PORT/?token=...): open it in any browser on this machine.  The server
listens on 127.0.0.1 only and refuses requests without the token.  Save writes only inside the folder
it was started in; Run runs `rocky7 run` on the saved file (run folders in reports/plan-runs/).
Stop it with Ctrl-C.
exit status: 0 stopped, 1 input wrong (mission, terrain, seed, port)
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a mission in the browser from the lander's stereo images",
        description="Start a local web server showing the lander's stereo panorama of the site: designate "
        "way-points and targets by stereo correlation, edit the mission with live diagnostics, save and run it.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("mission", metavar="MISSION", nargs="?", default=None,
                   help="mission file (.r7) to open; need not exist yet")
    p.add_argument("--terrain", default=None, metavar="NAME|PATH",
                   help="terrain name or file (default: the mission's `terrain` setting, else mars_nominal)")
    p.add_argument("--seed", default=None, metavar="N", help="seed (default: the mission's `seed` setting, else 0)")
    p.add_argument("--port", default="0", metavar="P", help="port on 127.0.0.1 (default: any free port)")
    p.set_defaults(func=run)


def _int(text: str, flag: str, lo: int, hi: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise UserError(f"{flag}: expected an integer {lo}..{hi}, got '{text}'") from None
    if not lo <= v <= hi:
        raise UserError(f"{flag}: expected an integer {lo}..{hi}, got {v}")
    return v


def run(args: argparse.Namespace) -> int:
    import socket

    from dsl.check import ResolvedSettings

    root = Path.cwd().resolve()
    seed = _int(args.seed, "--seed", 0, 2**32 - 1) if args.seed is not None else None
    port = _int(args.port, "--port", 0, 65535)
    mission = Path(args.mission) if args.mission else None
    settings = ResolvedSettings()
    if mission is not None:
        if mission.suffix != ".r7":
            raise UserError(f"{mission}: a mission file's name ends in .r7")
        if mission.exists():
            from dsl.compiler import compile_file

            res = compile_file(mission)
            if res.checked is not None:
                settings = res.checked.settings
            if res.errors:
                print(f"rocky7: {mission}: {len(res.errors)} error(s); the planner shows them", file=sys.stderr)
    terrain_name = args.terrain or settings.terrain
    seed = seed if seed is not None else settings.seed
    from rocky7.world.terrain import load_terrain
    from rocky7.world.terrain_file import read_terrain_file, resolve_terrain

    read_terrain_file(resolve_terrain(terrain_name))
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(("127.0.0.1", port))
        sock.listen(64)  # connections wait in the backlog until uvicorn serves them
    except OSError as err:
        sock.close()
        raise UserError(f"--port {port}: cannot listen on 127.0.0.1:{port}: {err.strerror or err}",
                        hint="choose another port, or --port 0 for any free one") from None
    print(f"rocky7 plan: rendering the lander's panorama of {terrain_name} (seed {seed}) and matching it...",
          file=sys.stderr, flush=True)
    from rocky7.gctl.server import Planner, make_app
    from rocky7.gctl.site import PlannerSite, SiteInfo

    terrain = load_terrain(terrain_name, seed, lander=settings.lander, start=settings.start)
    info = SiteInfo(str(terrain_name), seed, float(terrain.width), float(terrain.length),
                    (float(terrain.lander[0]), float(terrain.lander[1])), tuple(settings.start))
    site = PlannerSite(terrain, info, seed=seed, sun_time=settings.local_time)
    planner = Planner(site, root, mission=mission, terrain=args.terrain, seed=seed if args.seed is not None else None)
    app = make_app(planner)
    import uvicorn

    port = sock.getsockname()[1]
    print(f"rocky7 plan: open http://127.0.0.1:{port}/?token={planner.token}", flush=True)
    print("rocky7 plan: Ctrl-C stops the server", file=sys.stderr, flush=True)
    config = uvicorn.Config(app, log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    finally:
        planner.runs.stop_all()
        sock.close()
    return 0
