"""Node entry points (console_scripts): one module per node."""
