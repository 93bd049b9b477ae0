"""Experiments: the paper's protocols (Table 2, ablation, many maps, rho), MovingAI runs, and their tables."""
