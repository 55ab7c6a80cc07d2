"""replay.loop: the frame loop. Held inputs, the Replayer (handed a step and its config),
checkpoints, and the comparison with logged outputs (--check, --diff)."""
