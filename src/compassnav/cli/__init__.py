"""Command-line interface: ``compassnav <group> <command>``."""
