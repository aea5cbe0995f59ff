"""Tests of octo_casadi.plotting, one file per module."""
