"""``python -m bayesteach.web``: the same as ``bayesteach serve``."""

from __future__ import annotations

import argparse
import logging
import sys

from .cli import add_arguments, cmd_serve


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bayesteach.web",
                                     description="Serve the bayesteach teaching page.")
    add_arguments(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="log to stderr")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from ..store import StoreError

    try:
        return cmd_serve(args)
    except StoreError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"bayesteach serve: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
