"""dubious-sim: DUBIOUS (il)legible motion planning for mixed-motive, partial-view observers."""

__version__ = "0.1.0"
