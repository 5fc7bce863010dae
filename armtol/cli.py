"""The ``armtol`` command: ``serve`` (the viewer), ``analyze``, ``doe``, ``calibrate``, ``workspace``,
``sensitivity``, ``iso9283``, ``allocate``, ``robots``.

The headless sub-commands never import the viewer: ``viz`` (and so viser) is imported only by
``armtol serve``.
"""

from __future__ import annotations

import argparse
import os
import sys

from . import __version__


def _add_serve(sub) -> None:
    p = sub.add_parser("serve", help="start the browser viewer (viser) on the embedded PUMA 560 default")
    p.add_argument("--robot", default="puma560", help="preset name or robot file (.toml)")
    p.add_argument("--convention", choices=("standard", "modified"), default=None)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if busy)")
    p.add_argument("--shared", action="store_true",
                   help="teacher mode: every browser sees and drives one shared state")
    p.add_argument("--no-token", action="store_true",
                   help="do not require the access token in the URL (any local web page could then connect)")

    def run(args) -> int:
        from viz.server import serve  # the only place the viewer is imported

        status = serve(args)
        # End the process here. The server is stopped; what is left is the interpreter's own
        # finalisation (numba's thread pool, LLVM, viser's callback threads), which under CPU load
        # takes seconds and would wait for a busy callback: Ctrl-C must be quick and certain.
        import logging

        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)

    p.set_defaults(func=run)


def _add_robots(sub) -> None:
    p = sub.add_parser("robots", help="list the bundled robots, or print one as a table / robot file")
    p.add_argument("name", nargs="?", help="a preset name or robot file")
    p.add_argument("--convention", choices=("standard", "modified"), default=None)
    p.add_argument("--toml", action="store_true", help="print the robot as a robot file")

    def run(args) -> int:
        import kin

        if args.name is None:
            for name in kin.preset_names():
                r = kin.load_robot(name)
                print(f"{name:<10} {r.convention:<9} {r.n} joints {r.joint_types:<8} {r.description}")
            return 0
        r = kin.load_robot(args.name, convention=args.convention)
        print(kin.robot_to_toml(r) if args.toml else r.summary())
        return 0

    p.set_defaults(func=run)


def build_parser() -> argparse.ArgumentParser:
    from . import analyze

    parser = argparse.ArgumentParser(
        prog="armtol",
        description="Positioning-error analysis and compensation of serial robot arms from DH tolerances.",
    )
    parser.add_argument("--version", action="version", version=f"armtol {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_serve(sub)
    analyze.add_parser(sub)
    for name in ("doe_cli", "calibrate_cli", "workspace_cli", "sensitivity_cli", "iso9283_cli", "allocate_cli"):
        try:
            module = __import__(f"armtol.{name}", fromlist=["add_parser"])
        except ModuleNotFoundError as exc:
            if exc.name != f"armtol.{name}":
                raise
            continue
        module.add_parser(sub)
    _add_robots(sub)
    return parser


def _quiet_stdout() -> None:
    """After a closed pipe (``armtol robots | head -1``): send whatever is still buffered to
    /dev/null, so that the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Run one command. Status 0 on success, 2 on bad input or an unusable path (one line on stderr,
    ``armtol <cmd>: error: ...``, never a traceback), 130 on Ctrl-C. A reader that closes the pipe
    early (``armtol robots | head -1``) ends the command quietly with status 0."""
    command = "armtol"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"armtol {args.command}"
        status = int(args.func(args) or 0)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except (ValueError, TypeError) as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the command could not use; output paths are named by the command
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"{command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{command}: error: out of memory (ask for less: fewer samples, poses or candidates)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
