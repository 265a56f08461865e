"""Tools that make the package's data (not algorithms): the ORB vocabulary trainer."""
