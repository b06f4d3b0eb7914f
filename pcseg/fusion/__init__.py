"""Fusion of a labeled capture into one labeled 3D map (``pcseg map``)."""
