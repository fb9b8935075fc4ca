"""The Rerun sink: the recorder (``recorder``), the default layout (``blueprint``), documents,
style, and the headless viewer that renders recordings (``viewer``, ``snapshot``, ``figures``).

Import the module you need: this package imports nothing, so a command that only renders a
recording does not load the recorder.
"""
