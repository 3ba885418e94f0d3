"""onearm: a one-armed robot that teaches itself to crawl with a real-time neural network."""

__version__ = "0.1.0"
