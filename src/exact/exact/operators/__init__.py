"""ExACT core: operators."""
