"""offnao.sinks.rerun: the Rerun sink (columns, entities, blueprint) for files and live viewers."""
