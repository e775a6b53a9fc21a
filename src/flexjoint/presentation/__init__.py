"""Presentation: figures and the HTML report (files, degrees, captions)."""
