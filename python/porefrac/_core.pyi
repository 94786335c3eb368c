"""Type stubs for the native module built from ``crates/pyhf``."""

__version__: str
