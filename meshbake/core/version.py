"""meshbake's version: in reports, batch state (a new version rebakes) and ``meshbake --version``."""

__version__ = "0.3.0.dev0"
