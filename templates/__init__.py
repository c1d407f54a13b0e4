"""Jinja templates of the generated code (package data; the top-level templates/ folder)."""
