"""Tests of octo_casadi.optimal_control, one file per module."""
