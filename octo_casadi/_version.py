"""``octo_casadi.__version__``, from the installed package's metadata."""

from .trajectory import package_version

__version__ = package_version()
