"""The car and its road: parameters, the 7-DoF plant and its realizations, road profiles,
and the T-S fuzzy rule base (rules and memberships)."""
