"""How a path is executed: ruckig timing and MuJoCo tracking."""
