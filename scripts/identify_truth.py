"""The paper's identification workflow (Sections IV-V) on the blade-element truth of the 14-inch quad:
``multirotor-gym identify truth`` (same options), then the report printed.

    python scripts/identify_truth.py --out runs/identification

Writes report.md (Tables 3-10 analogues beside the paper's numbers), Figs. 5-7 as PNG and
identified_quad_x.toml into --out; one progress line per stage on stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path

from multirotor_gym.identification import cli_main


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    status = cli_main(["truth", *argv])
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv[:-1] else Path("runs/identification")
    if status == 0 and (out / "report.md").is_file():
        print((out / "report.md").read_text(encoding="utf-8"))
    return status


if __name__ == "__main__":
    sys.exit(main())
