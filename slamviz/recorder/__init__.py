"""The Rerun sink: recorder, default blueprint, documents and style."""

from slamviz.recorder.blueprint import default_blueprint, world_bounds
from slamviz.recorder.recorder import Recorder

__all__ = ["Recorder", "default_blueprint", "world_bounds"]
