"""The test suite: tests/<subpackage>/test_<module>.py mirrors octo_casadi/<subpackage>/<module>.py."""
