"""Input and output: scenario files, presets, NetCDF trajectories, atomic writes."""
