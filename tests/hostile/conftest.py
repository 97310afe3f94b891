"""The terrain tests' texture fixtures (seeded procedural images, a data-folder writer), shared here so
hostile training sets are built from the same ground as the terrain tests'."""

from __future__ import annotations

from terrain.conftest import dataset_writer, texture, texture_set  # noqa: F401 (fixtures by name)
