"""Crowds: fight groups by proximity, regrouping, and the parallel and distributed backends (paper section 8)."""
