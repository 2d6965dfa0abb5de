"""ExACT core: low-level control laws shared by the scripted operators, the simulator and the nodes."""
