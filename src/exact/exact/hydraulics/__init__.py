"""ExACT core: hydraulics."""
