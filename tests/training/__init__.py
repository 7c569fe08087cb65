"""Tests of the training package: version-2 data, DAgger."""
