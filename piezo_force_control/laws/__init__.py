"""The force laws, one module each, and the registry that names them (``mode``)."""
