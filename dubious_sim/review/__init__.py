"""How a run is shown: the Rerun recording and the figures."""
