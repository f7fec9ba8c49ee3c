"""granlog: the Peng-Ohta lattice model of granular compaction."""
__version__ = "0.1.0"
