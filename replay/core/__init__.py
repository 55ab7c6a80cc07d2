"""replay.core: records, tick, outputs, topics, schemas, field, geometry, params, errors.

The ground layer: every other package may import it; it imports nothing of ours.
"""
