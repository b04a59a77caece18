"""Tests mirroring the top-level packages."""
