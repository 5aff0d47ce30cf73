"""Event-based feature tracking: HASTE trackers and automatic seeding."""
