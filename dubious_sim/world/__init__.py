"""What the world is: scenario records and the checks of a scenario file."""
