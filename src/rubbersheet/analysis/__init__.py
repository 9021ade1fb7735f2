"""Analysis layer: measures from any trajectory, simulated or recorded."""
