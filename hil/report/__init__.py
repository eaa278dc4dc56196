"""The report page of recordings (``hil report``): a self-contained HTML page with their
settings, metrics and pictures, and for a ``hil reproduce`` folder its table and checks."""
