"""offnao.sinks: consumers of TickResults. Shapes (shared geometry), video, Rerun."""
