"""Integrations with robot middleware (optional extras)."""
