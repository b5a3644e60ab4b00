"""viewer: reserved for its issue; see README.md."""
