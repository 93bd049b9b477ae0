"""Train the default PPO (or SAC) baselines (both settings, or one) with `envs.rl.train`; print a summary per run.

    python scripts/train_ppo.py                      # both settings, defaults, into models/
    python scripts/train_ppo.py --obs goal --timesteps 200000 --seed 1 --out-dir /tmp/m
    python scripts/train_ppo.py --algo sac --obs waypoints --seed 0 --out-dir /tmp/m

Writes ``OUT_DIR/<algo>_<obs>_s<seed>.zip`` with its ``.json`` (config, wall time, final evaluation),
``.csv`` (learning curve) and the best checkpoint ``.best.zip``. Each setting is the same as
``agv-aco train --algo <algo> --obs <obs> --seed S --out ...``; an existing model is refused (never
overwritten). The protocol over seeds, scenes and algorithms is ``scripts/rl_protocol.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from envs.cli.train import DEFAULT_TIMESTEPS
from envs.rl.config import ALGO_DEFAULTS, ALGOS, OBS_SETTINGS, TrainConfig
from envs.rl.train import train

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Train the requested settings one after the other."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--obs", choices=(*OBS_SETTINGS, "both"), default="both")
    p.add_argument("--timesteps", type=int, default=None,
                   help=f"default: PPO {DEFAULT_TIMESTEPS:,}, SAC {ALGO_DEFAULTS['sac']['timesteps']:,}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", type=Path, default=ROOT / "models")
    args = p.parse_args(argv)
    settings = OBS_SETTINGS if args.obs == "both" else (args.obs,)
    for obs in settings:
        out = args.out_dir / f"{args.algo}_{obs}_s{args.seed}.zip"
        kw = {"timesteps": args.timesteps} if args.timesteps is not None else {}
        result = train(TrainConfig.for_algo(args.algo, obs=obs, seed=args.seed, **kw), out, overwrite=False)
        print(json.dumps({"out": str(out), "obs": obs, "timesteps": result["timesteps"], "wall_s": result["wall_s"],
                          "final_eval": result["final_eval"]}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
