"""Mapped into the ctroad package (see pyproject.toml)."""
