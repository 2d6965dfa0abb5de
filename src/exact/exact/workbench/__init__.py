"""ExACT core: workbench."""
