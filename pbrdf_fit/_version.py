"""The toolkit's version: the one place it is written (pyproject reads it, ``pbrdf_fit.__version__``
and ``pbrdf-fit --version`` print it). Kept free of imports so that build tools can read it."""

__version__ = "0.1.0"
