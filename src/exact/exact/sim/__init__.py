"""ExACT core: the virtual excavator (simulation loop, episodes, data generation, figures)."""
