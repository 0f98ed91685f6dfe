"""Inner loops (desired -> actual corner force): the ideal actuator and the
electrohydraulic actuator under ARC or backstepping force tracking."""
