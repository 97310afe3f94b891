"""amosctl: the adaptive neural locomotion runtime for AMOS II-like hexapods.

See README.md for the module map. The version is recorded in every log.
"""

__version__ = "0.1.0"
