"""homing: bearing-only visual homing for multicopters (Karimian & Tron)."""

__version__ = "0.1.0"
