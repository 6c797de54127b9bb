"""Helpers of the command line (option validators, the larger commands) used by
:mod:`isocert.cli`."""
