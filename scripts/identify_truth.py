"""The paper's identification workflow (Sections IV-V) on the blade-element truth of the 14-inch quad.

    python scripts/identify_truth.py --out runs/identification

Writes report.md (Tables 3-10 analogues beside the paper's numbers), Figs. 5-7 as PNG and
identified_quad_x.toml into --out; one progress line per stage on stderr.
"""

from __future__ import annotations

import argparse
import sys

from multirotor_gym.identification.report import truth_study


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/identification", help="report folder (default: %(default)s)")
    ap.add_argument("--block-size", type=int, default=300)
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--coverage-repeats", type=int, default=200)
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    res = truth_study(
        a.out,
        block_size=a.block_size,
        n_blocks=a.blocks,
        coverage_repeats=a.coverage_repeats,
        plots=not a.no_plots,
        seed=a.seed,
    )
    print((res["toml"].parent / "report.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
