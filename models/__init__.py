"""MJCF assets, installed as the package ``sim.models``."""
