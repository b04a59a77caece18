"""Tests of the learning layer."""
