"""compassnav: the CompassNav paper as software.

Generate Compass-Data (every candidate action annotated with its geodesic distance to
the goal), train a VLM navigation policy SFT-then-RFT with the gap-aware hybrid reward,
evaluate it on ObjectNav / Instance-Image-Goal navigation, and drive a robot with it.
"""

__version__ = "0.1.0"
