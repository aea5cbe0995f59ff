"""Tests of octo_casadi.model, one file per module."""
