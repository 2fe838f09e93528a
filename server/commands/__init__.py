"""Sub-commands of `pointandgo` that come in groups (`pointandgo db ...`, `pointandgo study ...`)."""
