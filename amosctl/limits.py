"""Every bound amosctl puts on untrusted input, in one place.

A profile, world, mission, calibration, wiring, log, image or model file may come from someone else (a
shared profile, a downloaded model, a log from another machine), so each reader refuses input that would
exhaust memory, time or the interpreter's stack before it gets that far. The numbers are chosen generous
for real files (the shipped ones are well inside them); docs/limits.md#limits gives each one's reason.
"""

from __future__ import annotations

# --- configuration files (TOML) and the TOML/JSON a log's metadata carries ---------------------------

MAX_CONFIG_BYTES = 1 << 20
"""Largest configuration file read (bytes): the shipped ones are under 5 KB."""

MAX_CONFIG_DEPTH = 32
"""Deepest nesting of tables and arrays in a configuration file: the shipped ones nest 4 deep."""

MAX_METADATA_BYTES = 4 << 20
"""Largest profile (JSON) or calibration (TOML) text read from a log's metadata (bytes)."""

MAX_ALLOWED_LISTED = 20
"""How many allowed values an error message lists before it says how many more there are."""

MAX_ERROR_INPUT_CHARS = 200
"""How much of an offending value an error message repeats (characters)."""

# --- images (terrain classifier) ---------------------------------------------------------------------

MAX_IMAGE_PIXELS = 16_000_000
"""Largest image decoded (width x height, px): a 16 MP photo; the robot's camera gives 160 x 120."""

MAX_IMAGE_BYTES = 64 << 20
"""Largest image file read (bytes)."""

# --- terrain model files (.skops) --------------------------------------------------------------------

MAX_MODEL_FILE_BYTES = 256 << 20
"""Largest model file opened (bytes): the shipped one is about 0.5 MB."""

MAX_MODEL_ARRAY_BYTES = 64 << 20
"""Largest single array a model file may declare (bytes): the shipped model's largest (its SVM support
vectors) is 0.35 MB; a 1000-word vocabulary in float32 is 0.5 MB, 8000 support vectors of 1000 features
in float64 are 64 MB."""

MAX_MODEL_TOTAL_BYTES = 256 << 20
"""Largest sum of the arrays of a model file (bytes)."""

# --- command-line numbers ----------------------------------------------------------------------------

REPLAY_RATE_MIN = 0.01
"""Slowest replay rate (x recorded speed): a 10 min log then takes about 17 h."""

REPLAY_RATE_MAX = 100.0
"""Fastest paced replay rate (x recorded speed); faster is ``--fast``."""

SEED_MAX = 2**32 - 1
"""Largest seed (NumPy's and MuJoCo's seeds are 32-bit unsigned)."""

# --- simulator worlds --------------------------------------------------------------------------------

MAX_WORLD_EXTENT_M = 1000.0
"""Largest absolute coordinate in a world file (m)."""

MAX_HEIGHTFIELD_CELLS = 4_000_000
"""Most heightfield cells of all a world's rough patches together (a 2000 x 2000 grid; about 32 MB of
float64 heights plus MuJoCo's copy)."""
