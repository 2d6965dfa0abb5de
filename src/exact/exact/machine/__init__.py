"""ExACT core: machine."""
