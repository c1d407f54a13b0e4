"""Code generation: NumPy and C modules for each partial reduced mechanism."""

from .generate import generate, generate_files

__all__ = ["generate", "generate_files"]
