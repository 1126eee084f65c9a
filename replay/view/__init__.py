"""``reel view``: episodes in rerun, on top of rerun's own MCAP importer (DESIGN.md section 4)."""
