"""Evaluation: specs and driver kinds, the rollout (plan + drive + metrics), tasks, sweeps, results files, summaries."""
