"""crawld: CPG crawling controller for the NAO humanoid."""

__version__ = "0.1.0"
