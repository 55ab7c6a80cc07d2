"""offnao: sim2d."""
