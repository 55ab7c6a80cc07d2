"""offnao: filters."""
