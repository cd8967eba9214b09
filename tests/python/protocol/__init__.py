"""Tests of protocol/: the DBC, the C codec against cantools, generated tables and LCM types."""
