"""orbatt's version: the one source (``orbatt --version``, ``master.__version__``, the wheel's
metadata through pyproject.toml's ``[tool.setuptools.dynamic]``, the manifest, the FMU cache's key).
A leaf module (layer of master.errors), so any layer can import it."""

__version__ = "0.2.0"
