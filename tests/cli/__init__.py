"""Tests of octo_casadi.cli, one file per module."""
