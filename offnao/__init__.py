"""offnao: offnao."""
