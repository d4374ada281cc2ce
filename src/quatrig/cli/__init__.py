"""The ``quatrig`` command line."""
