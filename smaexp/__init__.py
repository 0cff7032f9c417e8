"""smaexp: run, record, model and compare control experiments on SMA wire actuators."""

__version__ = "0.1.0"
