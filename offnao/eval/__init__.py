"""offnao.eval: the report's experiments re-staged in sim2d, sweeps, the report writer."""
