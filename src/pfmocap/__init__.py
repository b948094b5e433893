"""pfmocap — markerless human motion capture with particle filters."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pfmocap")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
