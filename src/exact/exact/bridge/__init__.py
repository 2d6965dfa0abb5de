"""ExACT core: bridge."""
