"""Figures (matplotlib): the paper figures and the beyond-the-paper figures."""
