"""The Rerun sink: recorder, default blueprint, documents and style."""

from slamviz.sinks.rerun.blueprint import default_blueprint, world_bounds
from slamviz.sinks.rerun.recorder import Recorder

__all__ = ["Recorder", "default_blueprint", "world_bounds"]
