"""orbatt master: runs FMU sets of coupled orbit–attitude scenarios with fmpy."""
__version__ = "0.1.0"
