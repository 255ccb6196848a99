"""Write the held-out robots of the scaling rules (quadturn.variants.HELDOUT) as URDFs: OUTDIR/NAME.urdf.

Usage: python scripts/heldout_robots.py OUTDIR
"""

from __future__ import annotations

import sys
from pathlib import Path

from quadturn.variants import write_heldout


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    for name, path in write_heldout(Path(argv[0])).items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
