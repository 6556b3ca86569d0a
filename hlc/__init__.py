"""High-level loco-manipulation: environments, perception, training and the ``hlc`` CLI."""

__version__ = "0.1.0"
