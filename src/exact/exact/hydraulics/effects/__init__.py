"""The effects of a valve model: :mod:`.base` (``Effect``, ``Param``, the registry), :mod:`.builtin` (shipped).

``base`` is what a plugin subclasses; ``builtin`` holds the physical effects of the library, registered under
their YAML ``type`` names. ``exact.hydraulics`` exports both (importing it registers the built-in effects).
"""
