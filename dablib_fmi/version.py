"""The dablib-fmi version (also in pyproject.toml); a module of its own so that every layer can
import it without importing the public API of ``dablib_fmi/__init__.py``."""

__version__ = "0.1.0"
