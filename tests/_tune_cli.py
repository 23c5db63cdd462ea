"""``ftsmc-pin tune`` as a script, for tests that interrupt it in a subprocess: the command's
own parser (``ftsmc_pin.tune.command.add_parser``) under a bare top-level parser."""

from __future__ import annotations

import argparse
import sys

from ftsmc_pin.tune.command import add_parser


def main(argv: list[str]) -> int:
    """Parse ``tune ...`` and run it."""
    parser = argparse.ArgumentParser(prog="ftsmc-pin")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
