"""An example digsite plugin (installed by ``make install`` for the tests)."""
