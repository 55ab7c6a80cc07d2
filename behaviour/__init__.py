"""offnao: behaviour."""
