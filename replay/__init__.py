"""replay: the ground of offnao.

* ``replay.core``: the log's record types and schemas, the Tick and Outputs, topics, field
  presets, geometry (one convention), parameter declarations and errors. Imports nothing of ours.
* ``replay.io``: reading and writing logs (MCAP), the annotated export.
* ``replay.loop``: held inputs, the Replayer (handed a step), checkpoints, check and diff.
"""
