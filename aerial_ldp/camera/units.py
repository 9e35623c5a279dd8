"""Length units of lens and flight figures (the paper's are imperial, Sec. IV.E)."""

__all__ = ["FEET", "INCH"]

FEET = 0.3048  # metres per international foot
INCH = 0.0254  # metres per inch
