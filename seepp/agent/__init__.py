"""See, plan, predict, act: the loop that checks plans by imagining them, then executes one."""
