"""The version of jaxcalli, defined here only: pyproject.toml reads it (hatch's dynamic version),
``jaxcalli.__version__`` and ``jaxcalli --version`` import it. No imports: reading it is cheap."""

__version__ = "0.1.0"
