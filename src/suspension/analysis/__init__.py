"""Analyses and figures built on simulations: inner-loop tracking and frequency
response, plots."""
