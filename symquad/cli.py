"""The ``symquad`` command line."""
from __future__ import annotations

import argparse
import json
import sys

from . import __version__
from . import params as params_mod


def _cmd_params(args) -> int:
    p = params_mod.load(args.params)
    if args.json:
        json.dump(p.as_json(), sys.stdout, indent=2, sort_keys=False)
        sys.stdout.write("\n")
        return 0
    print(f"parameter file: {p.path}")
    print("\nderived and model quantities (SI):")
    for name, q in p.derived.items():
        print(f"  {name:<22} {q.value:<14.6g} {q.unit:<9} {q.source}")
    print("\ninputs:")
    for section, entries in p.raw.items():
        for key, q in entries.items():
            print(f"  {section + '.' + key:<32} {q.value:<12.6g} {q.unit:<9} {q.source}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="symquad", description=__doc__)
    ap.add_argument("--version", action="version", version=f"symquad {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("params", help="show the parameters, derived values included")
    sp.add_argument("--params", metavar="FILE", help="parameter file (default: thesis platform)")
    sp.add_argument("--show", action="store_true", help="print every value (the default action)")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=_cmd_params)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except params_mod.ParamError as exc:
        print(f"symquad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
