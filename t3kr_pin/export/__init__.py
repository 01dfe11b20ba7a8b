"""Controllers exported for a real-time target: the simulator's compiled law as a self-contained C99 library.

:func:`export_controller` writes the library (:mod:`t3kr_pin.export.c_library`); :func:`build`
compiles it with the system C compiler.
"""

from t3kr_pin.export.c_library import CExport, build, export_controller

__all__ = ["CExport", "export_controller", "build"]
