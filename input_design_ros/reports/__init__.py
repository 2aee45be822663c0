"""Figures and summaries: of experiment results (``experiments``, ``cylinder``) and of a bag (``bag``)."""
