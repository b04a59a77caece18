"""Tests of the cohort layer."""
