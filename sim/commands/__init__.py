"""Subcommands of ``rover-mission``; each module has ``register(subparsers)``."""
