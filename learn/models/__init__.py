"""Policies for behavioural cloning: observation encoders, action heads, and the BC family."""
