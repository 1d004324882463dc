"""How a path is made: the DUBIOUS cost, STOMP, strategies and baselines."""
