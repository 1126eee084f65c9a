"""``reel view``: episodes in rerun, on top of rerun's own MCAP importer (ARCHITECTURE.md section 4)."""
