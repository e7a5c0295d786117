"""drake-ca: cooperative reciprocal collision avoidance for quadcopters in Drake."""

__version__ = "0.1.0"
