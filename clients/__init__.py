"""granflow clients: the command line and the Python HTTP client."""
