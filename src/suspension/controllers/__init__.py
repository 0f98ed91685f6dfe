"""Outer controllers (state -> desired corner forces): the protocol, passive, PDC
(T-S fuzzy and linear state feedback), LQR, backstepping, and the name registry."""
