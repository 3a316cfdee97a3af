"""``h5gym view``: a trajectory file in the browser (the optional viewer extra)."""

from __future__ import annotations

import argparse
import signal
from pathlib import Path
from types import FrameType

from h5gym.cli._help import examples
from h5gym.viewer import require_viewer


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="replay a trajectory file in your browser (3D, time slider, ZMP, support polygons)",
        description="Serve an interactive 3D page of a trajectory file: the robot replaying it, a time "
        "slider and a play button, the desired and multibody ZMP and the support polygons. Prints the "
        "page's address and runs until Ctrl-C. Needs the viewer extra (make setup-viewer).",
        epilog=examples(
            "h5gym view out/walk.npz                 # then open the address it prints",
            "h5gym view out/walk.npz --port 8090     # another port",
        ),
    )
    p.add_argument("trajectory", metavar="FILE", help="trajectory file (.npz), e.g. from h5gym generate")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to listen on; 0.0.0.0 shows the page to other machines (default 127.0.0.1)",
    )
    p.add_argument(
        "--port", type=int, default=8080, help="TCP port, the next free one if taken (default 8080)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the file, start the server, print its address, serve until Ctrl-C."""
    require_viewer()
    from h5gym.trajfile import load_trajectory
    from h5gym.viewer.app import ViewerApp
    from h5gym.viewer.scene import viewer_scene

    app = ViewerApp(
        viewer_scene(load_trajectory(args.trajectory)), args.host, args.port, Path(args.trajectory).name
    )
    print(f"h5gym view: {args.trajectory} at {app.url} (Ctrl-C to stop)", flush=True)
    # Ctrl-C and a termination request both stop the server (a process started in the background
    # of a shell script inherits an ignored SIGINT).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        app.run()
    except KeyboardInterrupt:
        print("h5gym view: stopped", flush=True)
    return 0


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt
