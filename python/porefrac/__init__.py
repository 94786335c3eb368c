"""porefrac: pore-scale thermo-hydro-mechanical simulation of hydraulic fracturing.

The heavy lifting is done in Rust (``porefrac._core``); this package is the Python front.
"""

from porefrac._core import __version__

__all__ = ["__version__"]
