"""ExACT core: data."""
