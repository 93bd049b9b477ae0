"""Gymnasium environments over a pymunk world: an AGV that drives the planner's paths."""
