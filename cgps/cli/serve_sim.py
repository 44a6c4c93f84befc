"""``cgps serve-sim``: a simulated Khepera answering the K-Team serial protocol (TCP or a pty)."""

from __future__ import annotations

import argparse
import sys
import threading
import time


def run(args: argparse.Namespace) -> int:
    from .errors import UsageError
    from ..robot.controller import make_env

    import cgps_sim.kserver as ks

    if args.baud not in ks.BAUD_RATES:
        raise UsageError(f"--baud must be one of {ks.BAUD_RATES}, got {args.baud}")
    if args.max_seconds is not None and args.max_seconds <= 0:
        raise UsageError(f"--max-seconds must be > 0, got {args.max_seconds}")
    if not args.pty and not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    try:
        env = make_env(args.arena, seed=args.seed)
    except (ValueError, FileNotFoundError, KeyError) as e:
        raise UsageError(f"cannot make the robot's world: {e}") from None
    env.ticks_per_step = 1
    config = ks.ServerConfig(baud=args.baud, latency=args.latency, faithful=args.faithful)
    server = ks.KheperaServer(env, config)
    stop = threading.Event()
    deadline = None if args.max_seconds is None else time.monotonic() + args.max_seconds
    clock = "wall clock (faithful)" if config.faithful else "virtual clock" + \
        (", real line latency" if config.latency else "")
    try:
        if args.pty:
            master, slave, path = ks.open_pty()
            print(f"serving a simulated Khepera on {path} ({args.baud} baud, {clock}); "
                  f"connect with --robot serial://{path}?baud={args.baud}", flush=True)
            server.serve_fd(master, stop, deadline)
        else:
            print(f"serving a simulated Khepera on tcp://127.0.0.1:{args.port} ({args.baud} baud, {clock})",
                  flush=True)
            try:
                server.serve_tcp(args.port, "127.0.0.1", stop, deadline)
            except OSError as e:
                raise UsageError(f"cannot listen on 127.0.0.1:{args.port}: {e.strerror or e}") from None
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    finally:
        env.close()
    return 0


def register(sub) -> None:
    d = sub.add_parser("serve-sim", help="a simulated Khepera on a serial line (K-Team protocol)")
    d.add_argument("--arena", default="default", help="arena name or JSON file")
    d.add_argument("--port", type=int, default=10020, help="TCP port on 127.0.0.1 (default 10020)")
    d.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal; prints its path")
    d.add_argument("--baud", type=int, default=9600, help="line speed of the latency model (9600, 19200, 38400)")
    d.add_argument("--latency", action="store_true",
                   help="commands and replies take their real time on the line (11 bits a byte)")
    d.add_argument("--faithful", action="store_true",
                   help="the robot's clock is the wall clock: it keeps moving while the line talks "
                        "(implies --latency)")
    d.add_argument("--seed", type=int, default=None, help="the world's seed until the host resets it")
    d.add_argument("--max-seconds", type=float, default=None, help="stop by itself after this long")
    d.set_defaults(func=run)
