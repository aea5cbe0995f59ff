"""Tests of octo_casadi.baseline, one file per module."""
