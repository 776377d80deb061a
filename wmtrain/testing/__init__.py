"""Helpers for tests and benchmarks (synthetic labels datasets); not used by the library itself."""
