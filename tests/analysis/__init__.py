"""Tests of octo_casadi.analysis, one file per module."""
