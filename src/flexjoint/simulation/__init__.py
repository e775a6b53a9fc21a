"""Simulation: the one driver, its problem/result types and its integration backends."""
