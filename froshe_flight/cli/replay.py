"""`froshe replay`: the ground-station page on a recorded run, or an animation of it."""
from __future__ import annotations

import argparse
from pathlib import Path

from froshe_flight.cli.options import (EXIT_COMPLETED, PORT, POSITIVE, Formatter, UsageError,
                                       page_error)


def _replay(args: argparse.Namespace) -> int:
    import threading

    from ground_station.replay import Replay
    from ground_station.web.server import WebServer, WebServerError

    try:
        replay = Replay(Path(args.folder))
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(exc) from None
    if args.video is not None:
        path = Path(args.video) if args.video else Path(args.folder) / "replay.gif"
        try:
            n = replay.write_video(path, fps=args.fps, every_s=args.every)
        except FileNotFoundError as exc:
            raise UsageError(exc) from None
        print(f"{path}: {n} pictures, {replay.start_s:.0f}-{replay.end_s:.0f} s of the run at {args.every:g} s each")
        return EXIT_COMPLETED
    server = WebServer(replay, args.web_host, args.web_port)
    try:
        url = server.start()
    except WebServerError as exc:
        raise page_error(exc) from None
    print(f"-- Replay of {args.folder}: {url}  (Ctrl-C to stop)", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return EXIT_COMPLETED


def add(sub) -> None:
    """`froshe replay`: its options."""
    rp = sub.add_parser("replay", help="the ground-station page on a recorded run, with a time slider",
                        formatter_class=Formatter)
    rp.add_argument("folder", help="a run's output folder (it holds replay.npz)")
    rp.add_argument("--web-host", default="127.0.0.1", help="address the page binds to")
    rp.add_argument("--web-port", type=PORT, default=8765, help="its TCP port (0: any free one)")
    rp.add_argument("--video", nargs="?", const="", default=None,
                    help="write an animation instead (.gif, or .mp4 when ffmpeg is installed; "
                         "without a name: FOLDER/replay.gif)")
    rp.add_argument("--fps", type=POSITIVE, default=10.0, help="animation pictures per second")
    rp.add_argument("--every", type=POSITIVE, default=1.0, help="run seconds per animation picture")
    rp.set_defaults(func=_replay)

