"""runner: reserved for its issue; see README.md."""
