"""Datasets from episodes: which ones, aligned how, decoded once into a memory-mapped cache (ARCHITECTURE.md §7)."""
