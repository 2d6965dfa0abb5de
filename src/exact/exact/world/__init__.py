"""ExACT core: world."""
