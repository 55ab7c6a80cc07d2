"""offnao.inspect: looking into a replay. info, the summary, truth, break expressions, the stepper."""
