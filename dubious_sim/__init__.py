"""dubious-sim: DUBIOUS (il)legible motion planning for mixed-motive, limited-observability observers."""

__version__ = "0.1.0"
