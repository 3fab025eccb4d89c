"""The robot models shipped with jaxocp (MJCF files, installed as the package data ``jaxocp.mjcf``)."""
