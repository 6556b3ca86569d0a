"""Training and evaluation drivers behind ``hlc train``, ``hlc eval`` and ``hlc play``."""
