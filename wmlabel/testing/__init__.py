"""Helpers for the tests and benchmarks, not used by the toolkit itself: scripted robot motions with the scenes
they were made for (:mod:`wmlabel.testing.scripted`) and scene comparisons (:mod:`wmlabel.testing.scenes`)."""
