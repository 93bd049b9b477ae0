"""Thin wrapper over `agv-aco reproduce` (the paper's Table 2 protocol): same options, e.g. --seeds 30 --ablation.

    python scripts/reproduce_table2.py [--seeds 30] [--maps 20] [--ablation] [--out results/reproduce]
"""

from __future__ import annotations

import sys

from envs.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
