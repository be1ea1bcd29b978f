"""The README's MuJoCo tables from the committed logs (no training, no torch): experts, RKL-VIM against
JS-VIM per task in each setting (main, raw, alpha0), the alpha = 0 ablation against main, and run times.

Run: ``python examples/mujoco_table.py [--results results/mujoco]``.
"""

from __future__ import annotations

import argparse

from tabular_fdiv.paper.mujoco import mujoco_markdown


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results/mujoco", help="the root holding main/, raw/, alpha0/")
    print(mujoco_markdown(ap.parse_args().results), end="")


if __name__ == "__main__":
    main()
