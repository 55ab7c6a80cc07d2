"""replay: the offnao log format, MCAP reading and writing, ticks and the frame loop."""
