"""sb3_odirl."""
