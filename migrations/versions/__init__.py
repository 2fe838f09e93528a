"""The migrations, one file each, oldest first by their number."""
