"""The Rerun sink: recorder, default blueprint, documents and style."""

from slamviz.sinks.rerun.blueprint import play_blueprint
from slamviz.sinks.rerun.recorder import Recorder

__all__ = ["Recorder", "play_blueprint"]
