"""Tests of octo_casadi.integration, one file per module."""
