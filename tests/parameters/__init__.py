"""Tests of octo_casadi.parameters, one file per module."""
