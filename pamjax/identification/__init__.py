"""Identification: a rig's muscle coefficients from its logs, with their identifiability."""
