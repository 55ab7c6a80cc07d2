"""replay.io: reading and writing offnao logs (MCAP), and the annotated export."""
