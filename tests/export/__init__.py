"""Tests of octo_casadi.export, one file per module."""
