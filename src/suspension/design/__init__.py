"""Design before a run: the T-S fuzzy H-infinity LMIs, their solution, the independent
certificate, diagnosis, design files and the design cache."""
