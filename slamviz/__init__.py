"""slamviz: see how 2D landmark EKF-SLAM thinks, step by step, in Rerun."""

from __future__ import annotations

__version__ = "0.1.0"
