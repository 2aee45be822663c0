"""Informative input design: the planning problem, convex–concave planners and baselines."""
