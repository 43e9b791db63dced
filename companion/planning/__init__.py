"""Flatness-based minimum-time planning (the paper's Sections 2-4.4, Appendices A-B)."""
