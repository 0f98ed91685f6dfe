"""Regenerate (``--write``) or check (``--check``) the designs shipped as package data for the
default config (:mod:`suspension.design.shipped`).

Run it after a change to the default car, a design preset or the design code (tests/test_shipped.py
says when a shipped design is missing or stale):

    .venv/bin/python scripts/ship_designs.py --write     # solves every shipped spec afresh (minutes)
    .venv/bin/python scripts/ship_designs.py --missing   # solves only the specs without a file
    .venv/bin/python scripts/ship_designs.py --check     # exit 1 if a file is missing or stale
"""

from __future__ import annotations

import argparse
import sys

from suspension.design.shipped import SHIPPED_DIR, missing_and_stale, write_shipped


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--write", action="store_true", help="solve every shipped spec afresh and write it")
    what.add_argument("--missing", action="store_true", help="solve and write only the specs without a file")
    what.add_argument("--check", action="store_true", help="list the missing and stale files; exit 1 if any")
    ap.add_argument("--dir", default=None, help=f"directory (default {SHIPPED_DIR})")
    args = ap.parse_args(argv)
    if args.write or args.missing:
        for path in write_shipped(args.dir, progress=lambda text: print(text, flush=True), missing_only=args.missing):
            print(f"wrote {path}")
        return 0
    missing, stale = missing_and_stale(args.dir)
    for name in missing:
        print(f"missing: {name}")
    for name in stale:
        print(f"stale: {name}")
    if not (missing or stale):
        print(f"every shipped design is in {args.dir or SHIPPED_DIR}")
    return 1 if missing or stale else 0


if __name__ == "__main__":
    sys.exit(main())
