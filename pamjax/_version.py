"""The installed pamjax's version (`pamjax.__version__`), "0.0.0" in a source tree not installed."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pamjax")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
