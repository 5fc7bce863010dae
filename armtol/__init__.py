"""armtol: positioning-error analysis and compensation of serial robot arms (command line)."""

__version__ = "0.1.0"
