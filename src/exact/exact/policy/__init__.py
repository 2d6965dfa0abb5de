"""ExACT core: policy."""
