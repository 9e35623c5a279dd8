"""Readers and writers of the georeferencing outputs (every write is atomic)."""

from aerial_ldp.io.atomic import atomic_path, write_bytes, write_json, write_text

__all__ = ["atomic_path", "write_bytes", "write_json", "write_text"]
