"""Tests of the infrastructure leaf."""
