"""Benchmarks behind ``vibes bench``; each prints its figure and a peer ratio."""
